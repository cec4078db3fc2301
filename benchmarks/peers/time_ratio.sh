#!/usr/bin/env bash
# Quick time ratio of our odometry chain against OpenCV's RgbdOdometry on one extracted session,
# interleaved round by round (the machine's load drifts over both alike); run_peers.sh is the full
# table. Needs the session extracted by run_peers.sh (or `recon run benchmarks/peers/peers.yaml
# --until extract_frames`).
#
#   benchmarks/peers/time_ratio.sh BUILD [ROUNDS=5] [SESSION=tum_fr1_rpy_450_649]
#
# Per round: ours = the three stages' manifest totals / pairs (features cache emptied first, as in
# run_peers.sh); the peer = median over pairs of (read new frame + compute), once with the
# pipeline's PNG/EXR readers and once with cv::imread for the colour, and its compute alone.
# Prints one line per round and the medians of the ratios.
set -euo pipefail
build=$(cd "${1:?usage: time_ratio.sh BUILD [ROUNDS] [SESSION]}" && pwd)
rounds=${2:-5}
session=${3:-tum_fr1_rpy_450_649}
here=$(cd "$(dirname "$0")" && pwd)
recon=${RECON_BIN:-$build/bin/recon}
peer=${PEER_BIN:-$build/bench/opencv_rgbd_odometry}
job="$here/peers.yaml"
export OMP_WAIT_POLICY=PASSIVE
dir=$("$recon" status "$job" | sed -n "s/^session $session (\(.*\))$/\1/p")
[[ -n "$dir" && -f "$dir/10_frames/manifest.yaml" ]] || { echo "time_ratio.sh: $session is not extracted" >&2; exit 2; }
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
json() { sed -n "s/.*\"$2\": \([0-9.]*\).*/\1/p" "$1"; }
for ((r = 1; r <= rounds; ++r)); do
  rm -f "$dir"/20_features/*.feat
  "$recon" run "$job" --session "$session" --from cache_features --until align_pairs --force --threads 2 --quiet >/dev/null
  ours=$(for st in 20_features 30_correspondences 40_pairwise; do
           sed -n '/^timings_s:/,/^[a-z]/s/^  total: //p' "$dir/$st/manifest.yaml"; done | awk '{s += $1} END {print s}')
  pairs=$(sed -n 's/^  pairs: //p' "$dir/40_pairwise/manifest.yaml")
  "$peer" --frames "$dir/10_frames" --method rgbd --threads 2 --out "$tmp/a.tum" --json "$tmp/a.json" >/dev/null
  "$peer" --frames "$dir/10_frames" --method rgbd --threads 2 --png-reader opencv --out "$tmp/b.tum" --json "$tmp/b.json" >/dev/null
  awk -v o="$ours" -v n="$pairs" -v a="$(json "$tmp/a.json" median_ms_per_pair_with_io)" \
      -v b="$(json "$tmp/b.json" median_ms_per_pair_with_io)" -v c="$(json "$tmp/a.json" median_ms_per_pair)" \
      'BEGIN { m = 1000 * o / n; printf "round %d: ours %.1f ms/pair | RgbdOdometry %.1f (cv::imread colour %.1f, compute %.1f) | ratios %.3f %.3f %.3f\n", '"$r"', m, a, b, c, m / a, m / b, m / c }'
done | tee "$tmp/rounds.txt"
awk '{ a[NR] = $(NF - 2); b[NR] = $(NF - 1); c[NR] = $NF }
     function med(v, n,   i, j, t) { for (i = 1; i <= n; ++i) for (j = i + 1; j <= n; ++j) if (v[j] < v[i]) { t = v[i]; v[i] = v[j]; v[j] = t }
                                    return n % 2 ? v[(n + 1) / 2] : (v[n / 2] + v[n / 2 + 1]) / 2 }
     END { printf "median ratio ours / RgbdOdometry: %.3f (with I/O, same readers), %.3f (cv::imread colour), %.3f (its compute alone)\n", med(a, NR), med(b, NR), med(c, NR) }' "$tmp/rounds.txt"
