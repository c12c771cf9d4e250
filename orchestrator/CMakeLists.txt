# The orchestrator: launch sets and supervision now; episodes, training drivers, benchmark
# suites and reports as the later pieces land.
quadnav_embed_text(LOCAL_YAML_SRC local_yaml ${PROJECT_SOURCE_DIR}/deploy/local.yaml)

add_library(quadnav_orchestrator STATIC
  src/benchmark.cpp
  src/child_process.cpp
  src/dds_nav_env.cpp
  src/launch_set.cpp
  src/metrics.cpp
  src/output_paths.cpp
  src/plot.cpp
  src/progress.cpp
  src/report.cpp
  src/train_commands.cpp
  src/scene_commands.cpp
  src/supervisor.cpp
  ${LOCAL_YAML_SRC})
target_include_directories(quadnav_orchestrator PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(quadnav_orchestrator PUBLIC quadnav_services quadnav_sim quadnav_learning quadnav_records CLI11::CLI11 PRIVATE quadnav_options)

add_executable(quadnav src/main.cpp)
target_compile_definitions(quadnav PRIVATE QUADNAV_VERSION="${PROJECT_VERSION}")
target_link_libraries(quadnav PRIVATE quadnav_orchestrator quadnav_options)
# GCC 12 reports a false -Wnull-dereference inside CLI11's string split when inlined here
set_source_files_properties(src/main.cpp PROPERTIES COMPILE_OPTIONS -Wno-null-dereference)
