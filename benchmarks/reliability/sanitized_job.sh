#!/usr/bin/env bash
# AddressSanitizer + UndefinedBehaviorSanitizer (+ LeakSanitizer) on a whole small job through
# `recon` (issue 22 item 9): a 30-frame TUM fr1/rpy session, the 3DTK uos corridor (three laser
# scans) and a 6-frame synthetic session, every stage, twice (the second run must find everything
# up to date), then `recon verify`. The job: benchmarks/reliability/small_job.sh. Any sanitizer
# report stops the program (halt_on_error) and is counted here.
#   bash benchmarks/reliability/sanitized_job.sh [BUILD=build-asan-clang] [OUT=/tmp/sanitized_job] [THREADS=2]
# BUILD, when not configured yet, is configured with the flags of `make test-sanitize`
# (RelWithDebInfo, -fsanitize=address,undefined, -fno-sanitize-recover=undefined) but by clang 14
# (OpenMP from libomp): GCC took about four times as long per file here. Only `recon` is built in
# it; an existing tree (e.g. make test-sanitize's build-asan, GCC) is used as it is.
# Results: benchmarks/reliability/results/2026-12-18-issue22-closeout.md.
set -uo pipefail
cd "$(dirname "$0")/../.."
build=${1:-build-asan-clang}
out=${2:-/tmp/sanitized_job}
threads=${3:-2}
if [ ! -f "$build/CMakeCache.txt" ]; then
  cmake -S . -B "$build" -DCMAKE_BUILD_TYPE=RelWithDebInfo -DRECON_BUILD_BENCHMARKS=OFF -DRECON_BUILD_TESTS=OFF \
    -DCMAKE_C_COMPILER=clang-14 -DCMAKE_CXX_COMPILER=clang++-14 \
    "-DCMAKE_CXX_FLAGS=-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined" \
    "-DCMAKE_C_FLAGS=-fsanitize=address,undefined" "-DCMAKE_EXE_LINKER_FLAGS=-fsanitize=address,undefined" || exit 1
fi
nice cmake --build "$build" -j2 --target recon || exit 1
grep -q 'fsanitize=address' "$build/CMakeCache.txt" || { echo "$build is not an ASan build"; exit 1; }

rm -rf "$out"
bash benchmarks/reliability/small_job.sh "$out" "$threads" || exit 0  # SKIPPED: no data
export ASAN_OPTIONS=detect_leaks=1:halt_on_error=1:abort_on_error=0:exitcode=86
export UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1
total=0
step() {  # label args...
  local label=$1
  shift
  local log=$out/$label.log
  /usr/bin/time -f '%e %U %S %M' -o "$out/$label.time" "$build/bin/recon" "$@" > "$log" 2>&1
  local rc=$?
  local asan ubsan lsan
  asan=$(grep -c 'ERROR: AddressSanitizer' "$log")
  ubsan=$(grep -c 'runtime error:' "$log")
  lsan=$(grep -c 'ERROR: LeakSanitizer' "$log")
  total=$((total + asan + ubsan + lsan))
  printf '%-8s exit %d, ASan %d, UBSan %d, LSan %d reports; wall/user/sys s, max RSS kB: %s\n' "$label" "$rc" \
    "$asan" "$ubsan" "$lsan" "$(cat "$out/$label.time")"
}
step run run "$out/job.yaml"
grep -E '^ *[a-z_]+ +(rpy30|corridor|synth) +' "$out/run.log" | sed 's/^/    /'
step rerun run "$out/job.yaml" --quiet
echo "    stages not up to date on the rerun (skipped ones aside): $(grep -E '^ *[a-z_]+ +(rpy30|corridor|synth) +' "$out/rerun.log" | grep -v 'up to date' | grep -vc ' skipped ')"
step verify verify "$out/job.yaml"
echo "sanitizer reports in total: $total (logs in $out)"
[ "$total" -eq 0 ]
