# The two entry points a new user needs (see README.md): `make demo` and `make test`.
# Both start with scripts/setup, which installs what is missing and is cheap when nothing is.
VENV   := $(CURDIR)/.venv/bin
BUILD  := build/firmware

.PHONY: setup demo test firmware firmware-size fuzz-short

setup:
	scripts/setup

# Native: core, unit tests (ctest), the virtual Due. The generator is the venv's nanopb 0.4.9.1.
firmware: setup
	cmake -S firmware -B $(BUILD) -G Ninja -DRIG_NANOPB_GENERATOR=$(VENV)/nanopb_generator
	cmake --build $(BUILD) -j2

# Cortex-M3 cross-compile of core + default model; prints flash and RAM (arm-none-eabi-size -A).
firmware-size: firmware
	cmake --build $(BUILD) --target firmware-size

# The frame and dispatch fuzzer (clang, libFuzzer + ASan/UBSan), built and run for a fixed
# number of inputs so it cannot go stale; benchmarks/bench_fuzz.sh is the long run.
fuzz-short: setup
	scripts/fuzz-frames --runs 10000

demo: firmware
	$(VENV)/host demo

# Everything is built first, so a test that needs a binary or a tool scripts/setup installs fails
# rather than skips (RIG_REQUIRE_BUILD, tests/build_required.py); a plain pytest skips it.
test: firmware firmware-size fuzz-short
	ctest --test-dir $(BUILD) --output-on-failure
	RIG_REQUIRE_BUILD=1 $(VENV)/python -m pytest -q
