# The two entry points a new user needs (see README.md): `make demo` and `make test`.
# Both start with scripts/setup, which installs what is missing and is cheap when nothing is.
VENV   := $(CURDIR)/.venv/bin
BUILD  := build/firmware
BUILD_M3 := build/firmware-m3

.PHONY: setup demo test firmware firmware-size

setup:
	scripts/setup

firmware: setup
	cmake -S firmware -B $(BUILD) -G Ninja -DPython3_EXECUTABLE=$(VENV)/python
	cmake --build $(BUILD) -j2

firmware-size: setup
	cmake -S firmware -B $(BUILD_M3) -G Ninja -DPython3_EXECUTABLE=$(VENV)/python \
	  -DCMAKE_TOOLCHAIN_FILE=cmake/cortex-m3.cmake
	cmake --build $(BUILD_M3) -j2 --target firmware-size

demo: setup
	$(VENV)/host demo

test: firmware firmware-size
	ctest --test-dir $(BUILD) --output-on-failure
	$(VENV)/python -m pytest -q
