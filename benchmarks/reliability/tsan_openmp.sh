#!/usr/bin/env bash
# ThreadSanitizer on the OpenMP code (issue 22 item 9): two of the OpenMP tests, each built twice
# with -fsanitize=thread, once by GCC against libgomp (not TSan-instrumented: its barriers and
# task queue are invisible to TSan) and once by clang against LLVM's libomp with the Archer tool
# (libarcher.so: tells TSan about OpenMP's synchronisation), and run with 2 and 4 threads.
#   bash benchmarks/reliability/tsan_openmp.sh [OUT=build-tsan]
# Prints one line per build, test and thread count: exit code, TSan warnings, gtest verdict; the
# reports themselves stay in OUT/<name>.<threads>.log; libomp-internal reports are suppressed
# (tsan_libomp.supp). Results: benchmarks/reliability/results/2026-12-18-tsan.md.
# Only the sources the two tests need are compiled (a few minutes), not the libraries.
set -uo pipefail
cd "$(dirname "$0")/../.."
out=${1:-build-tsan}
mkdir -p "$out"
common=(-std=c++17 -O1 -g -fno-omit-frame-pointer -fsanitize=thread -fopenmp -I. -I/usr/include/eigen3
        -I/usr/include/opencv4 -DEIGEN_MAX_ALIGN_BYTES=16 -DRECON_VERSION=\"tsan\")
libs=(-lgtest -lgtest_main -lpthread -lopencv_core -lyaml-cpp -lfmt -lcrypto)
# stage_parallel_test: ParallelForEach (pipeline/stage/parallel.h), the loop of every stage.
parallel_srcs=(tests/unit/stage_parallel_test.cc pipeline/stage/parallel.cc pipeline/stage/interrupt.cc)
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
