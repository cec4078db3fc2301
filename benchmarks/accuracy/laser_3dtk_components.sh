#!/usr/bin/env bash
# The 3DTK corridor scans through the six stages with our defaults, with slam6d's settings
# (config/jobs/slam6d_3dtk.yaml) and with one component of the default switched at a time; each run's
# align_pairs and refine_bundle steps against slam6d's .frames and against slam6d's own ICP carried to its
# iteration limit (benchmarks/accuracy/slam6d_reference_icp.py --metascan). One Markdown row per run.
#   bash benchmarks/accuracy/laser_3dtk_components.sh [BUILD=build] [OUT=/tmp/laser_3dtk_components]
set -euo pipefail
build=$(realpath "${1:-build}")
out=${2:-/tmp/laser_3dtk_components}
cd "$(dirname "$0")/../.."
data=$(realpath ../shared/data/3dtk_slam6d_example_scans)
[ -d "$data" ] || { echo "SKIPPED: ../shared/data/3dtk_slam6d_example_scans not found"; exit 0; }
mkdir -p "$out"
printf 'schema_version: 1\njob: {workspace: ws}\nsessions:\n  - {name: corridor, source: uos, path: %s}\n' "$data" >"$out/default.yaml"
sed "s#path: ../../../shared/data/3dtk_slam6d_example_scans#path: $data#; s#workspace: ../../workspace/slam6d_3dtk#workspace: ws#" \
  config/jobs/slam6d_3dtk.yaml >"$out/slam6d.yaml"
A=stages.align_pairs.laser R=stages.refine_bundle.laser
run() {  # name job --set...
  local name=$1 job=$2
  shift 2
  local sets=() s
  for s in "$@"; do sets+=(--set "$s"); done
  rm -rf "$out/$name" && mkdir -p "$out/$name" && cp "$out/$job.yaml" "$out/$name/job.yaml"
  /usr/bin/time -o "$out/$name/time" -f '%U + %S' "$build/bin/recon" run "$out/$name/job.yaml" --quiet "${sets[@]}" \
    >"$out/$name/log" 2>&1
  local t
  t=$(cat "$out/$name/time")
  local ws=$out/$name/ws/corridor
  local cmp
  cmp=$(/usr/bin/python3 benchmarks/accuracy/slam6d_reference_icp.py "$data" --metascan \
    --compare "$ws/40_pairwise/trajectory.tum" "$ws/50_refined/trajectory.tum")
  # lines after each trajectory: "vs .frames" then "vs this run's final"
  local p f ps fs
  p=$(printf '%s\n' "$cmp" | grep -A2 40_pairwise | sed -n 2p | sed 's/.*vs .frames: //')
  ps=$(printf '%s\n' "$cmp" | grep -A2 40_pairwise | sed -n 3p | sed "s/.*final: //")
  f=$(printf '%s\n' "$cmp" | grep -A2 50_refined | sed -n 2p | sed 's/.*vs .frames: //')
  fs=$(printf '%s\n' "$cmp" | grep -A2 50_refined | sed -n 3p | sed "s/.*final: //")
  printf '| %s | `%s` | %s | %s | %s | %s | %s |\n' "$name" "${*:-}" "$p" "$f" "$ps" "$fs" "$t"
}
echo '| run | --set | align_pairs vs .frames | refined vs .frames | align_pairs vs slam6d 50 it. | refined vs slam6d 50 it. | job CPU user + sys, s |'
echo '|---|---|---|---|---|---|---|'
run default default
run relax_off default "$R.relax=false"
run grid_normals default "$R.normal_radius_m=0"
run point_to_point default "$A.icp.method=point_to_point" "$R.relaxation.icp.method=point_to_point"
run voxels_1cm default "$A.voxel_size_m=0.01" "$A.radius_schedule_voxels=[50,20,10,5]" "$R.voxel_size_m=0.01"
run radius_25cm default "$A.radius_schedule_voxels=[5]" "$R.relaxation.icp.max_correspondence_distance_m=0.25"
run metascan default "$R.metascan=true"
run slam6d slam6d
run slam6d_pairwise slam6d "$R.metascan=false"
run slam6d_relax slam6d "$R.relax=true"
