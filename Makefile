# Front door: make run | test | build | setup | bench | reproduce | install | defaults | clean (calls cmake and ctest).
BUILD ?= build
JOBS  ?= 2
CMAKE_FLAGS ?= -DCMAKE_BUILD_TYPE=Release

.PHONY: setup configure build test test-scalar run bench bench-scale bench-peers reproduce install defaults clean format format-check fuzz fuzz-build test-fuzz test-sanitize

setup:
	bash scripts/install-deps

configure: setup
	cmake -S . -B $(BUILD) $(CMAKE_FLAGS)

build: configure
	cmake --build $(BUILD) -j$(JOBS)

# The whole test suite (unit + e2e), through ctest, after the scalar build's tests and the fuzzers'
# 30 s runs (test-fuzz, below).
test: build test-scalar test-fuzz
	cd $(BUILD) && ctest --output-on-failure -j$(JOBS) --timeout 600

# The SIMD code's scalar branches: the tests of the modules with AVX2/SSE2 paths (SURF, matching,
# PNG/EXR decoding), built for the x86-64 baseline, where those branches are the ones compiled.
SCALAR_TESTS = features_surf_test features_detector_test correspondence_matching_test io_color_image_test io_artifact_test
test-scalar: setup
	cmake -S . -B $(BUILD)-x86-64 $(CMAKE_FLAGS) -DRECON_ARCH=x86-64 -DRECON_BUILD_BENCHMARKS=OFF \
	  "-DRECON_TESTS=$(shell echo $(SCALAR_TESTS) | tr ' ' ';')"
	cmake --build $(BUILD)-x86-64 -j$(JOBS) --target $(SCALAR_TESTS)
	cd $(BUILD)-x86-64 && ctest --output-on-failure -j$(JOBS) --timeout 600

# The default job: built-in synthetic sessions, and the shared real session when ../shared is there.
run: build
	$(BUILD)/bin/recon run config/jobs/default.yaml

bench: build
	bash benchmarks/run_all.sh $(BUILD)

# The papers' tables (config/experiments) into workspace/reproduce/, with README.md: our rows beside
# the published ones and the command of each table.
reproduce: build
	bash benchmarks/accuracy/reproduce.sh $(BUILD) $(JOBS)

# recon and the stage executables into $(PREFIX)/bin, config/ into $(PREFIX)/share/rgbd-recon/config.
PREFIX ?= /usr/local
install: build
	cmake --install $(BUILD) --prefix $(PREFIX)
# Scaling (issue 23): synthetic walk sessions of SCALE_FRAMES frames through every stage, one
# process per stage (time, CPU, peak RSS); table and plot in $(BUILD)/bench-scale/.
SCALE_FRAMES ?= 1000 5000
bench-scale: build
	/usr/bin/python3 benchmarks/scale/run_scale.py --build $(BUILD) --frames $(SCALE_FRAMES) --threads $(JOBS)

bench-peers: build
	bash scripts/install-deps --peers
	bash benchmarks/peers/run_peers.sh $(BUILD)

# Regenerates config/defaults.yaml from the option structs.
defaults: build
	$(BUILD)/bin/recon defaults > config/defaults.yaml

# clang-format (.clang-format) over the C++ sources; format-check fails on any file it would change.
CXX_SOURCES = $(shell git ls-files '*.cc' '*.h')
format:
	clang-format-14 -i $(CXX_SOURCES)
format-check:
	clang-format-14 --dry-run --Werror $(CXX_SOURCES)

clean:
	rm -rf $(BUILD) $(BUILD)-x86-64 $(FUZZ_BUILD)

# libFuzzer targets (fuzz/*_fuzz.cc; clang-14, ASan + UBSan), built straight from the sources they
# test, each source compiled once into $(FUZZ_BUILD)/obj/ (no ccache). `make fuzz` runs each target
# FUZZ_SECONDS (default 300), `make test-fuzz` (part of `make test`) FUZZ_CI_SECONDS (30), FUZZ_JOBS at a
# time, from fresh seed corpora made of real files (../shared/data, config/jobs, fuzz/seeds) and the past
# crash inputs (fuzz/regressions); both fail on a crash, leak, UB report, timeout or out-of-memory
# (fuzz/run_fuzzers.sh; the input lands in $(FUZZ_BUILD)/artifacts/).
FUZZ_BUILD ?= build-fuzz
FUZZ_SECONDS ?= 300
FUZZ_CI_SECONDS ?= 30
FUZZ_JOBS ?= $(JOBS)
FUZZ_CXX ?= clang++-14
SHARED_DATA ?= ../shared/data
FUZZ_SANITIZE = -fsanitize=address,undefined -fno-sanitize-recover=undefined
# PCL itself is not instrumented: what is under test is the checks around it and our own parsers.
FUZZ_CFLAGS = -std=c++17 -g -O1 $(FUZZ_SANITIZE) -fsanitize=fuzzer-no-link -I. -I/usr/include/opencv4 \
  -I/usr/include/eigen3 $(shell pkg-config --cflags OpenEXR 2>/dev/null) \
  -I$(firstword $(wildcard /usr/include/pcl-1.*)) -DRECON_SOURCES_WITH_PCL=1 '-DRECON_VERSION="fuzz"'
FUZZ_IO = pipeline/io/file_util.cc pipeline/io/png_fast_read.cc pipeline/io/color_image.cc pipeline/core/memory_budget.cc
FUZZ_LIBS = -ldeflate -ljpeg -lcrypto -lopencv_imgcodecs -lopencv_core -lyaml-cpp -lfmt
FUZZ_TARGETS = png_fuzz jpeg_fuzz job_fuzz tum_list_fuzz exr_fuzz laser_scan_fuzz artifact_fuzz manifest_fuzz
fuzz_srcs_png_fuzz = pipeline/io/png_fast_read.cc
fuzz_srcs_jpeg_fuzz = $(FUZZ_IO)
fuzz_srcs_job_fuzz = $(FUZZ_IO) pipeline/config/job.cc pipeline/config/options.cc
FUZZ_EXR = pipeline/io/exr_depth.cc pipeline/io/exr_fast_read.cc pipeline/io/exr_fast_write.cc pipeline/io/depth_cache.cc
FUZZ_EXR_LIBS = $(shell pkg-config --libs OpenEXR 2>/dev/null) -lOpenEXRCore-3_1
FUZZ_LASER_LIBS = -lpcl_io -lpcl_common -lpcl_io_ply -lboost_filesystem
fuzz_srcs_tum_list_fuzz = $(FUZZ_IO) $(FUZZ_EXR) pipeline/sources/laser_scan.cc pipeline/sources/frame_source.cc \
  pipeline/io/tum_trajectory.cc
fuzz_libs_tum_list_fuzz = $(FUZZ_EXR_LIBS) $(FUZZ_LASER_LIBS)
fuzz_srcs_exr_fuzz = $(FUZZ_IO) $(FUZZ_EXR)
fuzz_libs_exr_fuzz = $(FUZZ_EXR_LIBS)
fuzz_srcs_laser_scan_fuzz = $(fuzz_srcs_tum_list_fuzz) pipeline/io/ply.cc
fuzz_libs_laser_scan_fuzz = $(fuzz_libs_tum_list_fuzz)
fuzz_srcs_artifact_fuzz = $(FUZZ_IO) $(FUZZ_EXR) pipeline/io/artifact.cc pipeline/io/frame_index.cc \
  pipeline/features/feature_file.cc pipeline/correspondence/corr_file.cc pipeline/registration/edge_file.cc
fuzz_libs_artifact_fuzz = $(FUZZ_EXR_LIBS)
fuzz_srcs_manifest_fuzz = $(FUZZ_IO) pipeline/io/manifest.cc
$(FUZZ_BUILD)/obj/%.o: %.cc
	@mkdir -p $(dir $@)
	$(FUZZ_CXX) $(FUZZ_CFLAGS) -MMD -MP -c $< -o $@
-include $(shell find $(FUZZ_BUILD)/obj -name '*.d' 2>/dev/null)
define FUZZ_RULE
$(FUZZ_BUILD)/$(1): $(addprefix $(FUZZ_BUILD)/obj/,$(patsubst %.cc,%.o,fuzz/$(1).cc $(fuzz_srcs_$(1))))
	$(FUZZ_CXX) -fsanitize=fuzzer $(FUZZ_SANITIZE) -o $$@ $$^ $(FUZZ_LIBS) $(fuzz_libs_$(1))
endef
$(foreach t,$(FUZZ_TARGETS),$(eval $(call FUZZ_RULE,$(t))))
fuzz-build:
	$(MAKE) -j$(JOBS) $(addprefix $(FUZZ_BUILD)/,$(FUZZ_TARGETS))
fuzz: fuzz-build
	bash fuzz/run_fuzzers.sh $(FUZZ_BUILD) $(FUZZ_SECONDS) $(FUZZ_JOBS) $(SHARED_DATA) $(FUZZ_TARGETS)
test-fuzz: fuzz-build
	bash fuzz/run_fuzzers.sh $(FUZZ_BUILD) $(FUZZ_CI_SECONDS) $(FUZZ_JOBS) $(SHARED_DATA) $(FUZZ_TARGETS)

# ASan + UBSan build of a subset of the suite: the readers (images, EXR, PLY, artifacts, lists,
# sources), the job loader and limits, the stage framework, and whole small jobs through the
# sanitized `recon` (the bad-input matrix). Its own target, not part of `make test`: it needs a
# second tree of every library and stage built with ASan (no cache hits from the Release tree).
SANITIZE_TESTS = io_color_image_test io_artifact_test io_tum_trajectory_test io_exr_depth_test io_ply_test \
  config_job_test config_options_test config_check_test sources_loaders_test stage_parallel_test stage_table_test \
  bad_input_matrix_test
test-sanitize: setup
	cmake -S . -B $(BUILD)-asan -DCMAKE_BUILD_TYPE=RelWithDebInfo -DRECON_BUILD_BENCHMARKS=OFF \
	  "-DCMAKE_CXX_FLAGS=-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined" \
	  "-DCMAKE_EXE_LINKER_FLAGS=-fsanitize=address,undefined" "-DRECON_TESTS=$(shell echo $(SANITIZE_TESTS) | tr ' ' ';')"
	cmake --build $(BUILD)-asan -j$(JOBS) --target recon $(SANITIZE_TESTS)
	cd $(BUILD)-asan && ASAN_OPTIONS=detect_leaks=0 ctest --output-on-failure -j$(JOBS) --timeout 900
