#!/usr/bin/env bash
# Why kept correspondences fail the 2 cm truth of quality.csv: per-match CSV from
# correspondence_truth_analysis (see its header), then tables over the kept matches by depth,
# by depth-window spread (near and far separately: depth edges), by true rotation per frame
# (motion blur / time offsets), residual quantiles per depth, and the precision under a
# depth-aware truth r <= max(2 cm, 3 sqrt(sigma(z_s)^2 + sigma(z_t)^2)), sigma(z) = 1.4e-3 z^2.
#   benchmarks/accuracy/correspondence_truth_histograms.sh <session_dir> [<TUM folder>] [BUILD=build]
# e.g. after `build/bin/recon run config/jobs/default.yaml --until filter_correspondences`:
#   benchmarks/accuracy/correspondence_truth_histograms.sh workspace/default/tum_fr1_rpy ../shared/data/tum_fr1_rpy_450_649
set -euo pipefail
session=$1
tum=${2:-}
build=${3:-build}
csv=$(mktemp)
trap 'rm -f "$csv"' EXIT
if [ -n "$tum" ]; then
  "$build/bench/correspondence_truth_analysis" "$session" "$tum/groundtruth.txt" "$tum/associations.txt" > "$csv"
else
  "$build/bench/correspondence_truth_analysis" "$session" > "$csv"
fi
# table <title> <awk value expression> <bin edges> [<awk row filter>]
table() {
  awk -F, -v edges="$3" -v label="$1" '
    BEGIN { ne = split(edges, e, " ") }
    NR == 1 { next }
    $4 == "kept" && ('"${4:-1}"') {
      x = '"$2"'; b = ne + 1
      for (k = 1; k <= ne; ++k) if (x < e[k]) { b = k; break }
      n[b]++; f[b] += $7 > 0.02; g[b] += $7 > 0.05; tot++; ftot += $7 > 0.02 }
    END {
      printf "%-16s %7s %6s %9s %9s %8s\n", label, "kept", "share", "r>2cm", "precision", "r>5cm"
      for (k = 1; k <= ne + 1; ++k) if (n[k]) {
        lo = k == 1 ? "-inf" : e[k - 1]; hi = k <= ne ? e[k] : "inf"
        printf "%-16s %7d %5.1f%% %9d %9.3f %8d\n", "[" lo "," hi ")", n[k], 100 * n[k] / tot, f[k], 1 - f[k] / n[k], g[k] }
      printf "%-16s %7d %6s %9d %9.4f\n\n", "all", tot, "", ftot, tot ? 1 - ftot / tot : 0 }' "$csv"
}
table "depth z_s (m)" '$5' "0.8 1.0 1.2 1.5 2.0 2.5 3.0"
table "spread, z<1.2 m" '($10 > $11 ? $10 : $11)' "0.01 0.02 0.05 0.1 0.2 0.5" '$5 < 1.2 && $6 < 1.2'
table "spread, z>=2 m" '($10 > $11 ? $10 : $11)' "0.02 0.05 0.1 0.2 0.5" '$5 >= 2'
table "rotation deg" '$16' "1 2 3 4 5"
echo "residual quantiles of the kept matches per depth (m): r_gt (frame-index poses), r_interp (mocap interpolated at the colour stamps), r_est (the pair's RANSAC transform)"
for c in 7 8 9; do
  name=$(head -1 "$csv" | cut -d, -f$c)
  awk -F, -v c=$c 'NR > 1 && $4 == "kept" { z = $5; print (z < 1) ? 0 : (z < 1.5) ? 1 : (z < 2) ? 2 : (z < 3) ? 3 : 4, $c }' "$csv" | sort -k1,1n -k2,2g |
    awk -v name="$name" '{ n[$1]++; v[$1, n[$1]] = $2 }
      END { split("<1m 1-1.5m 1.5-2m 2-3m >=3m", L, " ")
            for (b = 0; b < 5; ++b) if (n[b]) printf "  %-8s %-7s n=%6d p50 %.4f p90 %.4f p99 %.4f\n", name, L[b + 1], n[b],
              v[b, int(.5 * n[b]) + 1], v[b, int(.9 * n[b]) + 1], v[b, int(.99 * n[b]) + 1] }'
done
awk -F, 'NR > 1 { ss = 1.4e-3 * $5 * $5; st = 1.4e-3 * $6 * $6; g = 3 * sqrt(ss * ss + st * st); t = $7 <= (g > 0.02 ? g : 0.02); T += t
                  t2 = $7 <= 0.02; T2 += t2; if ($4 == "kept") { K++; TK += t; TK2 += t2; G += $7 > 0.10 } }
  END { printf "\nkept %d: 2 cm truth precision %.4f recall %.4f; depth-aware truth precision %.4f recall %.4f; kept with r_gt > 10 cm: %d (%.2f%%)\n",
        K, TK2 / K, TK2 / T2, TK / K, TK / T, G, 100 * G / K }' "$csv"
