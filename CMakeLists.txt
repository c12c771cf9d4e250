cmake_minimum_required(VERSION 3.25)
project(quadnav VERSION 0.1.0 LANGUAGES C CXX)

# quadnav: hierarchical vision navigation for a mini-cheetah class quadruped.
# One folder per process; `services/` is the runtime they share, `idl/` the contract.

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE RelWithDebInfo)
endif()

option(QUADNAV_WERROR "Treat compiler warnings as errors" OFF)
option(QUADNAV_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(QUADNAV_BUILD_TESTS "Build the GoogleTest suites" ON)
option(QUADNAV_BUILD_BENCH "Build the benchmarks under bench/" ON)
option(QUADNAV_FUZZ "Build only the libFuzzer targets of tests/fuzz (clang; see docs/testing.md)" OFF)

if(QUADNAV_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang" OR NOT CMAKE_C_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "QUADNAV_FUZZ needs clang for libFuzzer; configure with "
      "-DCMAKE_C_COMPILER=clang -DCMAKE_CXX_COMPILER=clang++ in a fresh build folder "
      "(got ${CMAKE_C_COMPILER_ID} and ${CMAKE_CXX_COMPILER_ID}), or run scripts/fuzz")
  endif()
  if(QUADNAV_SANITIZE)
    message(FATAL_ERROR "QUADNAV_FUZZ brings its own sanitizers; leave QUADNAV_SANITIZE off")
  endif()
  # everything compiled here (generated code too) reports coverage to libFuzzer and runs under
  # ASan and UBSan; tests/fuzz links the fuzzer runtime into each target
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-sanitize-recover=undefined
    -fno-omit-frame-pointer)
endif()

set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
set(CMAKE_LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/lib)
set(CMAKE_ARCHIVE_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/lib)

include(cmake/QuadnavOptions.cmake)

# The commit checkpoints record as the code that trained them: read on every build (not only at
# configure time) into a one-function library, so a checkpoint never names a stale commit.
set(QUADNAV_GIT_COMMIT_CPP ${CMAKE_BINARY_DIR}/generated/git_commit.cpp)
add_custom_target(quadnav_git_commit_stamp
  COMMAND ${CMAKE_COMMAND} -DSOURCE_DIR=${PROJECT_SOURCE_DIR} -DOUT=${QUADNAV_GIT_COMMIT_CPP}
          -P ${PROJECT_SOURCE_DIR}/cmake/GitCommit.cmake
  BYPRODUCTS ${QUADNAV_GIT_COMMIT_CPP}
  COMMENT "Reading the git commit")
add_library(quadnav_git_commit STATIC ${QUADNAV_GIT_COMMIT_CPP})
add_dependencies(quadnav_git_commit quadnav_git_commit_stamp)

find_package(CycloneDDS REQUIRED)
find_package(yaml-cpp REQUIRED)
find_package(spdlog REQUIRED)
find_package(fmt REQUIRED)
find_package(CLI11 REQUIRED)
find_package(Threads REQUIRED)

add_subdirectory(idl)
add_subdirectory(services)
add_subdirectory(sim_service)
if(QUADNAV_FUZZ)
  # the fuzzers need the parsers and their libraries only: no services, tests, benches or torch
  add_subdirectory(tests/fuzz)
  return()
endif()
add_subdirectory(controller_service)
add_subdirectory(perception_service)
add_subdirectory(orchestrator)

if(QUADNAV_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  include(GoogleTest)
  add_subdirectory(tests)
endif()

if(QUADNAV_BUILD_BENCH)
  add_subdirectory(bench)
endif()

# `cmake --install build --prefix /usr/local` (docs/deploy.md): the three services and the CLI,
# and the data they look for beside their folder, PREFIX/share/quadnav (the shipped models and
# the robot's URDF; QUADNAV_DATA_DIR overrides it)
install(TARGETS sim_service controller_service perception_service quadnav foothold_rig
  RUNTIME DESTINATION bin)
install(DIRECTORY perception_service/models/ DESTINATION share/quadnav/models)
install(DIRECTORY sim_service/robots DESTINATION share/quadnav)
# what a robot computer needs beside them, without a checkout: the DDS configs, the systemd
# units with their install script (PREFIX/share/quadnav/systemd/install), and the docs the
# units name
install(DIRECTORY deploy/cyclonedds DESTINATION share/quadnav)
install(DIRECTORY deploy/systemd DESTINATION share/quadnav USE_SOURCE_PERMISSIONS)
install(DIRECTORY docs/ DESTINATION share/doc/quadnav)
