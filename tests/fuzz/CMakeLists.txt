# libFuzzer targets: one per parser of outside input (docs/testing.md, "Fuzzing"). Built only
# with -DQUADNAV_FUZZ=ON and clang; scripts/fuzz configures, builds and runs them.

# quadnav_fuzz(NAME LIBS...): tests/fuzz/NAME_fuzz.cpp as the target NAME_fuzz
function(quadnav_fuzz name)
  add_executable(${name}_fuzz ${name}_fuzz.cpp)
  target_compile_options(${name}_fuzz PRIVATE -fsanitize=fuzzer,address,undefined)
  target_link_options(${name}_fuzz PRIVATE -fsanitize=fuzzer,address,undefined)
  target_link_libraries(${name}_fuzz PRIVATE ${ARGN} quadnav_options)
endfunction()

quadnav_fuzz(config quadnav_services yaml-cpp)
quadnav_fuzz(urdf quadnav_sim_io)
quadnav_fuzz(scene quadnav_sim_io)
quadnav_fuzz(records quadnav_records)
quadnav_fuzz(samples quadnav_services)
target_include_directories(samples_fuzz PRIVATE ${PROJECT_SOURCE_DIR}/tests/support)
