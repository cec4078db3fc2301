#!/usr/bin/env bash
# Peer odometry benchmark: our pipeline (cache_features + filter_correspondences + align_pairs)
# against OpenCV 4.6 cv::rgbd (RgbdOdometry, ICPOdometry, RgbdICPOdometry) and Open3D 0.16
# (compute_rgbd_odometry, hybrid and colour terms), frame-to-frame, on the same extracted frames
# (10_frames of the sessions in benchmarks/peers/peers.yaml), 2 threads each.
#
#   benchmarks/peers/run_peers.sh BUILD [RUNS=3]
#
# Environment (all optional):
#   RECON_BIN      recon executable (default BUILD/bin/recon; a copy keeps a rebuild from changing
#                  it in the middle of a long run)
#   PEER_BIN       opencv_rgbd_odometry to use (default BUILD/bench/opencv_rgbd_odometry; when
#                  missing it is built standalone: cmake -S benchmarks/peers -B PEER_BUILD)
#   PEER_BUILD     standalone build folder of the peer program (default BUILD/peers)
#   SESSIONS       space-separated subset of the job's sessions (default: all that were extracted)
#   THREADS        threads of every method (default 2)
#   O3D_MAX_PAIRS  Open3D runs on the first N pairs of each session only (default 40; 0 = all):
#                  it takes seconds per pair here. Our trajectory is also scored on the same span.
#   OUT            results file (default benchmarks/peers/results/<date>.md)
#   O3D_RECON_DATASETS  space-separated TUM-layout folders (associations.txt, groundtruth.txt): after
#                  the table, Open3D's whole reconstruction system runs once on each
#                  (open3d_reconstruction.py: fragments, registration, refinement, integration; minutes
#                  per set) and is scored with `recon eval` against the set's groundtruth.txt. Off by
#                  default. Results in O3D_RECON_OUT/<set>/ (default /work/scratch/o3d_recon), outside
#                  the repository; one summary line per set. Alone:
#                    /usr/bin/python3 benchmarks/peers/open3d_reconstruction.py --dataset DIR --recon BUILD/bin/recon
#
# Protocol, per run (RUNS runs; each run does every session and every method in turn so that the
# machine's load drifts over all of them alike):
#   ours:   the features cache is emptied, then `recon run peers.yaml --session S --from
#           cache_features --until align_pairs --force --threads THREADS`; time per pair = the three
#           stages' manifest timings_s.total / pairs (extraction excluded: the peers get the same
#           extracted frames; the stages' own reading of frames and writing of artifacts included).
#   peers:  one process per method; time per pair = the median over pairs of (read new frame +
#           the method's work for the pair), also reported without the read. The OpenCV peers read
#           the frames with the pipeline's own PNG and EXR decoders (the same cost as ours); RgbdOdometry
#           runs once more with cv::imread for the colour (row "colour read by cv::imread").
# Every trajectory is scored with `recon eval` against 10_frames/reference.tum (see summarize.py
# for the origin pre-alignment) and the medians over runs go into one markdown table per session.
# OMP_WAIT_POLICY=PASSIVE is exported for every method: on this shared, oversubscribed 2-core
# machine spinning OpenMP barriers cost Open3D (fine-grained parallel loops) a factor of about two.
set -euo pipefail
build=${1:?usage: run_peers.sh BUILD [RUNS=3]}
runs=${2:-3}
here=$(cd "$(dirname "$0")" && pwd)
root=$(cd "$here/../.." && pwd)
build=$(cd "$build" && pwd)
job="$here/peers.yaml"
recon=${RECON_BIN:-$build/bin/recon}
threads=${THREADS:-2}
o3d_max=${O3D_MAX_PAIRS:-40}
out=${OUT:-$here/results/$(date +%F).md}
export OMP_WAIT_POLICY=PASSIVE

[[ -x "$recon" ]] || { echo "run_peers.sh: $recon not found (build the project first)" >&2; exit 2; }
peer=${PEER_BIN:-$build/bench/opencv_rgbd_odometry}
if [[ ! -x "$peer" ]]; then
  pb=${PEER_BUILD:-$build/peers}
  cmake -S "$here" -B "$pb" -DCMAKE_BUILD_TYPE=Release >/dev/null
  cmake --build "$pb" -j2 >/dev/null
  peer="$pb/opencv_rgbd_odometry"
fi
/usr/bin/python3 -c "import open3d" 2>/dev/null || echo "run_peers.sh: python3-open3d missing: Open3D rows skipped" >&2
have_o3d=$(/usr/bin/python3 -c "import open3d; print(1)" 2>/dev/null || echo 0)

echo "== extracting frames (not timed)"
"$recon" run "$job" --until extract_frames --threads "$threads" --quiet

declare -A ws
sessions=()
while read -r name dir; do
  [[ -n "${SESSIONS:-}" && " $SESSIONS " != *" $name "* ]] && continue
  [[ -f "$dir/10_frames/manifest.yaml" ]] || { echo "SKIPPED session $name (no extracted frames)"; continue; }
  ws[$name]=$dir
  sessions+=("$name")
done < <("$recon" status "$job" | sed -n 's/^session \([^ ]*\) (\(.*\))$/\1 \2/p')

for s in "${sessions[@]}"; do
  d=${ws[$s]}
  rm -rf "$d/peers"
  mkdir -p "$d/peers/depth_npy"
  "$peer" --frames "$d/10_frames" --export-depth-npy "$d/peers/depth_npy" >/dev/null
done

wall() { awk -v a="$1" -v b="$2" 'BEGIN {printf "%.3f", b - a}'; }
for ((r = 1; r <= runs; ++r)); do
  for s in "${sessions[@]}"; do
    d=${ws[$s]}
    rd="$d/peers/run$r"
    mkdir -p "$rd"
    echo "== run $r/$runs $s"
    # ours
    rm -f "$d"/20_features/*.feat
    t0=$(date +%s.%N)
    "$recon" run "$job" --session "$s" --from cache_features --until align_pairs --force --threads "$threads" --quiet >/dev/null
    t1=$(date +%s.%N)
    cp "$d/40_pairwise/trajectory.tum" "$rd/ours.tum"
    cp "$d/40_pairwise/edges.tsv" "$rd/ours.edges.tsv"
    for st in 20_features 30_correspondences 40_pairwise; do cp "$d/$st/manifest.yaml" "$rd/ours.$st.manifest.yaml"; done
    printf '%s\n' "$(wall "$t0" "$t1")" > "$rd/ours.wall_s"
    echo "   ours: $(cat "$rd/ours.wall_s") s"
    # OpenCV
    for m in rgbd icp rgbdicp; do
      echo -n "   "
      "$peer" --frames "$d/10_frames" --method "$m" --threads "$threads" --out "$rd/opencv_$m.tum" --json "$rd/opencv_$m.json"
    done
    echo -n "   (cv::imread) "
    "$peer" --frames "$d/10_frames" --method rgbd --png-reader opencv --threads "$threads" --out "$rd/opencv_rgbd_cvread.tum" \
      --json "$rd/opencv_rgbd_cvread.json"
    # Open3D
    if [[ "$have_o3d" == 1 ]]; then
      for j in hybrid color; do
        echo -n "   "
        /usr/bin/python3 "$here/open3d_odometry.py" --frames "$d/10_frames" --depth-npy "$d/peers/depth_npy" --jacobian "$j" \
          --threads "$threads" --max-pairs "$o3d_max" --out "$rd/open3d_$j.tum" --json "$rd/open3d_$j.json"
      done
    fi
  done
done

for s in "${sessions[@]}"; do rm -rf "${ws[$s]}/peers/depth_npy"; done  # scratch (~1 MB per frame)

mkdir -p "$(dirname "$out")"
args=()
for s in "${sessions[@]}"; do args+=("$s=${ws[$s]}"); done
/usr/bin/python3 "$here/summarize.py" --recon "$recon" --runs "$runs" --threads "$threads" --o3d-max-pairs "$o3d_max" \
  --command "${RECON_BIN:+RECON_BIN=$RECON_BIN }${PEER_BIN:+PEER_BIN=$PEER_BIN }benchmarks/peers/run_peers.sh $* (THREADS=$threads O3D_MAX_PAIRS=$o3d_max${SESSIONS:+ SESSIONS=\"$SESSIONS\"})" \
  --out "$out" "${args[@]}"
echo "== wrote $out"

if [[ -n "${O3D_RECON_DATASETS:-}" && "$have_o3d" == 1 ]]; then
  for ds in $O3D_RECON_DATASETS; do
    echo "== Open3D reconstruction system on $ds"
    /usr/bin/python3 "$here/open3d_reconstruction.py" --dataset "$ds" --recon "$recon" --threads "$threads" \
      --out "${O3D_RECON_OUT:-/work/scratch/o3d_recon}/$(basename "$ds")" || echo "   FAILED (see its logs/)"
  done
fi
