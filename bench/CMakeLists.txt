# Benchmarks: each writes bench-results/<name>.json with ratios against a reference measured in
# the same run. `make bench` runs them all (scripts/bench).
add_executable(bench_dds_latency dds_latency/dds_latency.cpp)
target_link_libraries(bench_dds_latency PRIVATE quadnav_services quadnav_options)

add_executable(bench_sim sim/sim_bench.cpp)
target_link_libraries(bench_sim PRIVATE quadnav_sim quadnav_services quadnav_options)
add_dependencies(bench_sim sim_service stand_controller)

add_executable(bench_controller controller/controller_bench.cpp)
target_link_libraries(bench_controller PRIVATE quadnav_controller quadnav_sim quadnav_services quadnav_options)
add_dependencies(bench_controller sim_service controller_service)

add_executable(bench_perception perception/perception_bench.cpp)
target_link_libraries(bench_perception PRIVATE quadnav_learning quadnav_services quadnav_options)
add_dependencies(bench_perception perception_service)
# GCC 12 reports a false -Wnull-dereference inside CLI11's string split when inlined here
set_source_files_properties(perception/perception_bench.cpp PROPERTIES COMPILE_OPTIONS -Wno-null-dereference)

add_executable(bench_benchmark benchmark/benchmark_bench.cpp)
target_link_libraries(bench_benchmark PRIVATE quadnav_learning quadnav_services quadnav_records quadnav_options)
add_dependencies(bench_benchmark quadnav sim_service controller_service perception_service quadnav_models)
set_source_files_properties(benchmark/benchmark_bench.cpp PROPERTIES COMPILE_OPTIONS -Wno-null-dereference)
