#!/usr/bin/env bash
# Runs libFuzzer targets for SECONDS each, JOBS at a time, each from a fresh corpus: the seed corpora
# (fuzz/seed_corpora.sh: real files of SHARED_DATA, config/jobs, fuzz/seeds) plus the inputs that once
# crashed it (fuzz/regressions/<target>/). Prints one line per target (executions, coverage at the
# start and the end, features, corpus, peak RSS) and fails when any run ends with a crash, a leak, an
# undefined-behaviour report, a timeout or an out-of-memory (libFuzzer's exit code, or a report in the
# log); the input that did it is in BUILD/artifacts/, the log in BUILD/logs/<target>.log.
#   bash fuzz/run_fuzzers.sh BUILD SECONDS JOBS SHARED_DATA TARGET...   (make test-fuzz, make fuzz)
set -uo pipefail
cd "$(dirname "$0")/.."
build=${1:?usage: run_fuzzers.sh BUILD SECONDS JOBS SHARED_DATA TARGET...}
seconds=${2:?}
jobs=${3:?}
data=${4:?}
shift 4
[ $# -gt 0 ] || { echo "run_fuzzers.sh: no target"; exit 2; }
rm -rf "$build/corpus" "$build/logs"
mkdir -p "$build/logs" "$build/artifacts"
bash fuzz/seed_corpora.sh "$build/corpus" "$data" || exit 1
for d in fuzz/regressions/*/; do
  [ -d "$build/corpus/$(basename "$d")" ] && cp "$d"* "$build/corpus/$(basename "$d")/"
done

run_one() {  # target: runs it, then prints its line and returns non-zero on any finding
  local t=$1 log=$build/logs/$1.log rc
  (cd "$build" && exec "./$t" -max_total_time="$seconds" -rss_limit_mb=2048 -max_len=1048576 -timeout=60 \
     -print_final_stats=1 -artifact_prefix="artifacts/$t-" "corpus/$t/") > "$log" 2>&1
  rc=$?
  local inited last execs rss reports
  inited=$(grep -m1 -oE 'INITED cov: [0-9]+' "$log" | grep -oE '[0-9]+$')
  last=$(grep -E '(DONE|pulse|NEW|REDUCE) +cov:' "$log" | tail -1)
  execs=$(grep -m1 -oE 'stat::number_of_executed_units: [0-9]+' "$log" | grep -oE '[0-9]+$')
  rss=$(grep -m1 -oE 'stat::peak_rss_mb: +[0-9]+' "$log" | grep -oE '[0-9]+$')
  reports=$(grep -cE 'ERROR: (AddressSanitizer|LeakSanitizer|libFuzzer)|runtime error:|^SUMMARY: ' "$log")
  printf '%-16s exit %d, executions %s, cov %s -> %s, ft %s, corpus %s, peak RSS %s MB, reports %d\n' "$t" "$rc" \
    "${execs:-?}" "${inited:-?}" "$(grep -oE 'cov: [0-9]+' <<< "$last" | grep -oE '[0-9]+')" \
    "$(grep -oE 'ft: [0-9]+' <<< "$last" | grep -oE '[0-9]+')" "$(grep -oE 'corp: [0-9]+' <<< "$last" | grep -oE '[0-9]+')" \
    "${rss:-?}" "$reports"
  if [ "$rc" -ne 0 ] || [ "$reports" -ne 0 ]; then
    grep -m3 -E 'ERROR:|runtime error:|^SUMMARY:|Test unit written' "$log" | sed 's/^/    /'
    return 1
  fi
}

failed=0
running=0
for t in "$@"; do
  [ -x "$build/$t" ] || { echo "$t: $build/$t not built"; failed=1; continue; }
  run_one "$t" &
  running=$((running + 1))
  if [ "$running" -ge "$jobs" ]; then
    wait -n || failed=1
    running=$((running - 1))
  fi
done
while [ "$running" -gt 0 ]; do
  wait -n || failed=1
  running=$((running - 1))
done
if [ "$failed" -ne 0 ]; then
  echo "fuzzing FAILED (logs in $build/logs, inputs in $build/artifacts)"
  exit 1
fi
echo "fuzzing: $# targets, ${seconds} s each, no crash, leak, UB, timeout or out-of-memory"
