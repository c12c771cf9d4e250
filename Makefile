# quadnav: the two commands a user needs are `make demo` and `make test`.
#   make demo      install missing packages, build, run the demo
#   make test      install missing packages, build, run every test
#   make bench     build, run every benchmark under bench/, JSON into bench-results/
#   make sanitize  ASan + UBSan build of the tests in build-asan/, then run them
#   make format    clang-format the C++ sources
BUILD_DIR ?= build
export QUADNAV_BUILD_DIR := $(BUILD_DIR)

.PHONY: all build demo test bench sanitize format clean

all: build

build:
	@scripts/bootstrap

demo: build
	@scripts/demo

test: build
	@cd $(BUILD_DIR) && ctest -j2 --output-on-failure --timeout 300

bench: build
	@scripts/bench

sanitize:
	@QUADNAV_BUILD_DIR=build-asan QUADNAV_CMAKE_ARGS="-DQUADNAV_SANITIZE=ON -DQUADNAV_BUILD_BENCH=OFF" scripts/bootstrap
	@cd build-asan && ctest -j2 --output-on-failure --timeout 600 --label-exclude torch

format:
	@git ls-files '*.cpp' '*.hpp' | xargs clang-format -i

clean:
	rm -rf $(BUILD_DIR) build-asan
