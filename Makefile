# Front door: make run | test | build | setup | bench | defaults | clean (calls cmake and ctest).
BUILD ?= build
JOBS  ?= 2
CMAKE_FLAGS ?= -DCMAKE_BUILD_TYPE=Release

.PHONY: setup configure build test test-scalar run bench bench-peers defaults clean format format-check

setup:
	bash scripts/install-deps

configure: setup
	cmake -S . -B $(BUILD) $(CMAKE_FLAGS)

build: configure
	cmake --build $(BUILD) -j$(JOBS)

# The whole test suite (unit + e2e), through ctest, after the scalar build's tests.
test: build test-scalar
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
	rm -rf $(BUILD) $(BUILD)-x86-64
