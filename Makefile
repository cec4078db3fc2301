# Front door: make run | test | build | setup | bench | defaults | clean (calls cmake and ctest).
BUILD ?= build
JOBS  ?= 2
CMAKE_FLAGS ?= -DCMAKE_BUILD_TYPE=Release

.PHONY: setup configure build test run bench bench-peers defaults clean

setup:
	bash scripts/install-deps

configure: setup
	cmake -S . -B $(BUILD) $(CMAKE_FLAGS)

build: configure
	cmake --build $(BUILD) -j$(JOBS)

# The whole test suite (unit + e2e), through ctest.
test: build
	cd $(BUILD) && ctest --output-on-failure -j$(JOBS) --timeout 600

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

clean:
	rm -rf $(BUILD)
