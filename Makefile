# The two set-up commands of the README, and a few conveniences.
#   make demo   install dependencies, build (release), serve + predict a character on the embedded default
#   make test   install dependencies, build (dev: optimized, asserts on), run the test suites,
#               then every libFuzzer target for FUZZ_SECONDS (clang build in build/fuzz)
TEST_PRESET ?= dev
RUN_PRESET ?= release
TEST_LABELS ?= unit|gradcheck|parity|data|mpi|integration
FUZZ_SECONDS ?= 15

.PHONY: deps demo test fuzz build-test build-release fixtures bench clean

deps:
	bash deploy/install-deps.sh

build-test: deps
	cmake --preset $(TEST_PRESET)
	cmake --build --preset $(TEST_PRESET)

build-release: deps
	cmake --preset $(RUN_PRESET)
	cmake --build --preset $(RUN_PRESET)

test: build-test
	ctest --preset $(TEST_PRESET) -L "$(TEST_LABELS)" -j2
	FUZZ_SECONDS=$(FUZZ_SECONDS) bash tests/fuzz/run.sh

# Only the libFuzzer targets (clang, ASan + UBSan), e.g. `make fuzz FUZZ_SECONDS=300`.
fuzz: deps
	FUZZ_SECONDS=$(FUZZ_SECONDS) bash tests/fuzz/run.sh

# serve (rig-server + mpirun workers on free ports) → predict a character → out/demo/*.glb
# and the npy layout → stop (client/demo.sh).
demo: build-release
	bash client/demo.sh build/$(RUN_PRESET)

# Regenerates tests/fixtures from the PyTorch oracle (needs python3-torch: deploy/install-deps.sh --oracle).
fixtures:
	bash deploy/install-deps.sh --oracle
	/usr/bin/python3 tests/reference/make_fixtures.py

clean:
	rm -rf build out
