#!/usr/bin/env bash
# ThreadSanitizer on the OpenMP code (issue 22 item 9): two of the OpenMP tests, each built twice
# with -fsanitize=thread, once by GCC against libgomp (not TSan-instrumented: its barriers and
# task queue are invisible to TSan) and once by clang against LLVM's libomp with the Archer tool
# (libarcher.so: tells TSan about OpenMP's synchronisation), and run with 2 and 4 threads.
#   bash benchmarks/reliability/tsan_openmp.sh [OUT=build-tsan]
# Prints one line per build, test and thread count: exit code, TSan warnings, gtest verdict; the
# reports themselves stay in OUT/<name>.<threads>.log; libomp-internal reports are suppressed
# (tsan_libomp.supp). Results: benchmarks/reliability/results/2026-12-18-tsan.md.
# Only the sources the two tests need are compiled (a few minutes), not the libraries; then the
# whole recon on a small job (below).
set -uo pipefail
cd "$(dirname "$0")/../.."
out=${1:-build-tsan}
mkdir -p "$out"
common=(-std=c++17 -O1 -g -fno-omit-frame-pointer -fsanitize=thread -fopenmp -I. -I/usr/include/eigen3
        -I/usr/include/opencv4 -DEIGEN_MAX_ALIGN_BYTES=16 -DRECON_VERSION=\"tsan\")
libs=(-lgtest -lgtest_main -lpthread -lopencv_core -lyaml-cpp -lfmt -lcrypto)
# stage_parallel_test: ParallelForEach (pipeline/stage/parallel.h), the loop of every stage.
parallel_srcs=(tests/unit/stage_parallel_test.cc pipeline/stage/parallel.cc pipeline/stage/interrupt.cc
               pipeline/core/memory_budget.cc)
# fusion_voxel_map_test: the voxel map's sharded parallel integration and its determinism checks.
voxel_srcs=(tests/unit/fusion_voxel_map_test.cc pipeline/fusion/voxel_map.cc pipeline/fusion/depth_filter.cc
            pipeline/io/ply.cc pipeline/io/file_util.cc pipeline/config/options.cc)

build() {  # compiler name srcs...
  local cxx=$1 name=$2
  shift 2
  local extra=()
  [[ $cxx == clang++* ]] && extra=(-fopenmp=libomp)
  if [ ! -x "$out/$name" ] || [ -n "$(find "$@" -newer "$out/$name" 2>/dev/null)" ]; then
    nice "$cxx" "${common[@]}" "${extra[@]}" "$@" "${libs[@]}" -o "$out/$name" 2> "$out/$name.build.log" ||
      { echo "$name: build failed ($out/$name.build.log)"; return 1; }
  fi
}

run() {  # label binary threads halt(0|1) [env...]
  local name=$1 bin=$2 threads=$3 halt=$4
  shift 4
  local log=$out/$name.$threads.log
  env OMP_NUM_THREADS="$threads" \
    TSAN_OPTIONS="halt_on_error=$halt exitcode=66 suppressions=$PWD/benchmarks/reliability/tsan_libomp.supp" "$@" \
    "$out/$bin" > "$log" 2>&1
  local rc=$?
  local warnings verdict where
  warnings=$(grep -c '^WARNING: ThreadSanitizer' "$log")
  verdict=$(grep -E '^\[  (PASSED|FAILED)  \]' "$log" | head -1)
  where=$(grep -m1 -A6 '^WARNING: ThreadSanitizer' "$log" | grep -m1 -E '#[0-9]+ ' | sed 's/^ *//; s/ (BuildId.*//' | cut -c1-110)
  printf '%-24s threads %d: exit %d, %s TSan warnings%s, %s%s\n' "$name" "$threads" "$rc" "$warnings" \
    "$([ "$halt" = 1 ] && echo ' (stops at the first)')" "${verdict:-no gtest verdict}" "${where:+; first: $where}"
}

build g++ parallel_gcc "${parallel_srcs[@]}"
build clang++ parallel_clang "${parallel_srcs[@]}"
build g++ voxel_gcc "${voxel_srcs[@]}"
build clang++ voxel_clang "${voxel_srcs[@]}"
# libomp loads Archer by itself when the program has TSan (it prints "Archer detected ..." with
# ARCHER_OPTIONS=verbose=1); OMP_TOOL=disabled runs without it. The runs expected to report
# stop at the first warning (halt 1): a full run of them takes many minutes of reports.
[ -x "$out/parallel_gcc" ] && run parallel_gcc parallel_gcc 2 1
[ -x "$out/parallel_clang" ] && run parallel_clang_no_tool parallel_clang 2 1 OMP_TOOL=disabled
[ -x "$out/voxel_gcc" ] && run voxel_gcc voxel_gcc 2 1
for t in 2 4; do
  [ -x "$out/parallel_clang" ] && run parallel_clang+archer parallel_clang "$t" 0
  [ -x "$out/voxel_clang" ] && run voxel_clang+archer voxel_clang "$t" 0
done

# The whole `recon` under TSan on the small job of benchmarks/reliability/small_job.sh (every
# stage of an RGB-D, a laser and a synthetic session): the project built by clang 14 with
# -fsanitize=thread and OpenMP from libomp (FindOpenMP picks -fopenmp=libomp for clang) in
# TSAN_BUILD (configured as below when absent; a third full build tree, about an hour on 2 cores).
# Skipped with RECON_TSAN_WHOLE=0. Libraries not built by us (OpenCV, PCL, Ceres) are not
# instrumented: races inside them are not seen, their calls are.
[ "${RECON_TSAN_WHOLE:-1}" = 0 ] && exit 0
tb=${TSAN_BUILD:-build-tsan-clang}
if [ ! -f "$tb/CMakeCache.txt" ]; then
  cmake -S . -B "$tb" -DCMAKE_BUILD_TYPE=RelWithDebInfo -DRECON_BUILD_BENCHMARKS=OFF -DRECON_BUILD_TESTS=OFF \
    -DCMAKE_C_COMPILER=clang-14 -DCMAKE_CXX_COMPILER=clang++-14 \
    "-DCMAKE_CXX_FLAGS=-fsanitize=thread -fno-omit-frame-pointer" "-DCMAKE_C_FLAGS=-fsanitize=thread" \
    "-DCMAKE_EXE_LINKER_FLAGS=-fsanitize=thread" > "$out/recon_tsan.configure.log" 2>&1 ||
    { echo "recon (TSan): configure failed ($out/recon_tsan.configure.log)"; exit 1; }
fi
nice cmake --build "$tb" -j2 --target recon > "$out/recon_tsan.build.log" 2>&1 ||
  { echo "recon (TSan): build failed ($out/recon_tsan.build.log)"; exit 1; }
for t in 2 4; do
  job=$out/recon_job.$t
  rm -rf "$job"
  bash benchmarks/reliability/small_job.sh "$job" "$t" > /dev/null || { echo "recon (TSan): SKIPPED (no data)"; break; }
  log=$out/recon_job.$t.log
  env TSAN_OPTIONS="halt_on_error=0 exitcode=66 suppressions=$PWD/benchmarks/reliability/tsan_libomp.supp" \
    "$tb/bin/recon" run "$job/job.yaml" --quiet > "$log" 2>&1
  rc=$?
  warnings=$(grep -c '^WARNING: ThreadSanitizer' "$log")
  where=$(grep -m1 -A6 '^WARNING: ThreadSanitizer' "$log" | grep -m1 -E '#[0-9]+ ' | sed 's/^ *//; s/ (BuildId.*//' | cut -c1-110)
  printf '%-24s threads %d: exit %d, %s TSan warnings%s\n' "recon run (small job)" "$t" "$rc" "$warnings" \
    "${where:+; first: $where}"
done
