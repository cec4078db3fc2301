#!/usr/bin/env bash
# Seed 000's table per session of the paper experiments (config/experiments/paper_{far,middle,near}.yaml:
# a synthetic scene at 2.5 / 1.5 / 0.8 m and a real session at a similar depth), plus what the paper
# lacked: precision and recall after each filter against the reference poses, and time per pair.
#   benchmarks/accuracy/paper_table.sh [BUILD=build]     (runs the experiments first)
#   WORKSPACE=workspace/reproduce benchmarks/accuracy/paper_table.sh   (workspaces under that folder)
#   FORCE=1 benchmarks/accuracy/paper_table.sh            (reruns filter_correspondences even when up
#                                                          to date, for fresh timings)
#   SCENES="far" RECON_SET="stages.extract_frames.max_frames=4" ...  (a subset, with extra --set
#                                                          overrides: tests/e2e/reproduce_test.cc)
# Table 1 (stats.csv, medians over the session's consecutive pairs): SURF matches, after angle,
#   3-D pairs (after lift), after the three filters (distance, area, curvature), the true-inlier
#   precision of those (quality.csv, as table 2's curvature row), filter time per pair.
# Table 2 (quality.csv, summed over the pairs; only matches with depth in both frames can be
#   checked): a match is true when the reference motion maps it within true_inlier_m (2 cm);
#   after each step, precision = true kept / kept and recall = true kept / true matches, and the
#   true / false matches the step removed.
set -euo pipefail
build=${1:-build}
cd "$(dirname "$0")/../.."
read -r -a scenes <<< "${SCENES:-far middle near}"
ws_root=${WORKSPACE:-workspace}
[[ "$ws_root" = /* ]] || ws_root=$PWD/$ws_root
extra=()
for kv in ${RECON_SET:-}; do extra+=(--set "$kv"); done
for scene in "${scenes[@]}"; do
  job=config/experiments/paper_$scene.yaml
  ws=(--set "job.workspace=$ws_root/paper_$scene" ${extra[@]+"${extra[@]}"})
  "$build/bin/recon" run "$job" "${ws[@]}" --until filter_correspondences --quiet >/dev/null
  if [ "${FORCE:-0}" = 1 ]; then
    "$build/bin/recon" run "$job" "${ws[@]}" --only filter_correspondences --force --quiet >/dev/null
  fi
done

printf '| experiment | session | pairs | SURF matches | after angle | 3-D pairs | after 3 filters | precision after 3 filters | filters ms/pair (median) |\n'
printf '|---|---|---|---|---|---|---|---|---|\n'
for scene in "${scenes[@]}"; do
  for stats in $ws_root/paper_$scene/*/30_correspondences/stats.csv; do
    session=$(basename "$(dirname "$(dirname "$stats")")")
    # True-inlier precision of what the three filters keep, over the session's pairs (quality.csv:
    # the matches with depth in both frames; "-" without reference poses).
    precision=-
    quality=$(dirname "$stats")/quality.csv
    [ -f "$quality" ] && precision=$(awk -F, '
      NR == 1 { for (i = 1; i <= NF; ++i) col[$i] = i; next }
      { kept += $col["with_depth"]; true_kept += $col["true_inliers"]
        for (s = 1; s <= 5; ++s) { split("angle lift distance area curvature", steps, " ")
          kept -= $col[steps[s] "_rejected_true"] + $col[steps[s] "_rejected_false"]; true_kept -= $col[steps[s] "_rejected_true"] } }
      END { if (kept > 0) printf "%.4f", true_kept / kept; else printf "-" }' "$quality")
    awk -F, -v scene="$scene" -v session="$session" -v precision="$precision" '
      NR == 1 { for (i = 1; i <= NF; ++i) col[$i] = i; next }
      { n++; m[n] = $col["matches"]; a[n] = $col["after_angle"]; l[n] = $col["after_lift"];
        c[n] = $col["after_curvature"]; t[n] = $col["filters_total_us"] / 1000 }
      function median(v, k,   i, j, x) { for (i = 2; i <= k; ++i) { x = v[i]; for (j = i - 1; j >= 1 && v[j] > x; --j) v[j + 1] = v[j]; v[j + 1] = x }
                                          return k % 2 ? v[(k + 1) / 2] : (v[k / 2] + v[k / 2 + 1]) / 2 }
      END { printf "| %s | %s | %d | %g | %g | %g | %g | %s | %.2f |\n", scene, session, n, median(m, n), median(a, n),
                   median(l, n), median(c, n), precision, median(t, n) }' "$stats"
  done
done

echo
printf '| experiment | session | checked matches | true | step | kept | precision | recall | removed true | removed false |\n'
printf '|---|---|---|---|---|---|---|---|---|---|\n'
for scene in "${scenes[@]}"; do
  for quality in $ws_root/paper_$scene/*/30_correspondences/quality.csv; do
    [ -f "$quality" ] || continue
    session=$(basename "$(dirname "$(dirname "$quality")")")
    awk -F, -v scene="$scene" -v session="$session" '
      NR == 1 { for (i = 1; i <= NF; ++i) if ($i ~ /_rejected_true$/) { s = $i; sub(/_rejected_true$/, "", s); steps[++ns] = s; ct[ns] = i; cf[ns] = i + 1 }
                for (i = 1; i <= NF; ++i) col[$i] = i; next }
      { w += $col["with_depth"]; t += $col["true_inliers"]; for (k = 1; k <= ns; ++k) { rt[k] += $ct[k]; rf[k] += $cf[k] } }
      END { kept = w; tk = t
            printf "| %s | %s | %d | %d | (input) | %d | %.4f | %.4f | | |\n", scene, session, w, t, kept, kept ? tk / kept : 0, t ? tk / t : 0
            for (k = 1; k <= ns; ++k) { kept -= rt[k] + rf[k]; tk -= rt[k]
              printf "| | | | | %s | %d | %.4f | %.4f | %d | %d |\n", steps[k], kept, kept ? tk / kept : 0, t ? tk / t : 0, rt[k], rf[k] } }' "$quality"
  done
done
