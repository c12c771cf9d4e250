# quadnav: the two commands a user needs are `make demo` and `make test`.
#   make demo      install missing packages, build, run the demo
#   make test      install missing packages, build, run every test, then each fuzzer 10 s
#   make bench     build, run every benchmark under bench/, JSON into bench-results/
#   make sanitize  ASan + UBSan build of the tests in build-asan/, then run them
#   make fuzz      clang libFuzzer build in build-fuzz/, each target FUZZ_SECONDS (10) s alone
#   make format    clang-format the C++ sources
BUILD_DIR ?= build
FUZZ_SECONDS ?= 10
export QUADNAV_BUILD_DIR := $(BUILD_DIR)

.PHONY: all build demo test bench sanitize fuzz format clean

all: build

build:
	@scripts/bootstrap

demo: build
	@scripts/demo

test: build
	@cd $(BUILD_DIR) && ctest -j2 --output-on-failure --timeout 300
	@scripts/fuzz --seconds $(FUZZ_SECONDS) --seed 1

bench: build
	@scripts/bench

sanitize:
	@QUADNAV_BUILD_DIR=build-asan QUADNAV_CMAKE_ARGS="-DQUADNAV_SANITIZE=ON -DQUADNAV_BUILD_BENCH=OFF" scripts/bootstrap
	@cd build-asan && ctest -j2 --output-on-failure --timeout 600 --label-exclude torch

fuzz:
	@scripts/fuzz --seconds $(FUZZ_SECONDS)

format:
	@git ls-files '*.cpp' '*.hpp' | xargs clang-format -i

clean:
	rm -rf $(BUILD_DIR) build-asan
