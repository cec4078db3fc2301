#!/usr/bin/env bash
# Seed 000's table (SURF matches, after angle, 3-D pairs, after the three filters) per session of
# the paper experiments, as medians over the session's consecutive pairs, from stats.csv.
#   benchmarks/accuracy/paper_table.sh [BUILD=build]     (runs the experiments first)
set -euo pipefail
build=${1:-build}
cd "$(dirname "$0")/../.."
printf '| experiment | session | pairs | SURF matches | after angle | 3-D pairs | after 3 filters | filters ms/pair |\n|---|---|---|---|---|---|---|---|\n'
for scene in far middle near; do
  job=config/experiments/paper_$scene.yaml
  "$build/bin/recon" run "$job" --until filter_correspondences --quiet >/dev/null
  for stats in workspace/paper_$scene/*/30_correspondences/stats.csv; do
    session=$(basename "$(dirname "$(dirname "$stats")")")
    awk -F, -v scene="$scene" -v session="$session" '
      NR == 1 { for (i = 1; i <= NF; ++i) col[$i] = i; next }
      { n++; m[n] = $col["matches"]; a[n] = $col["after_angle"]; l[n] = $col["after_lift"];
        c[n] = $col["after_curvature"]; t[n] = $col["filters_total_us"] / 1000 }
      function median(v, k,   i, j, x) { for (i = 2; i <= k; ++i) { x = v[i]; for (j = i - 1; j >= 1 && v[j] > x; --j) v[j + 1] = v[j]; v[j + 1] = x }
                                          return k % 2 ? v[(k + 1) / 2] : (v[k / 2] + v[k / 2 + 1]) / 2 }
      END { printf "| %s | %s | %d | %g | %g | %g | %g | %.1f |\n", scene, session, n, median(m, n), median(a, n),
                   median(l, n), median(c, n), median(t, n) }' "$stats"
  done
done
