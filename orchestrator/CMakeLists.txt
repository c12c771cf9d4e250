# The orchestrator: launch sets and supervision now; episodes, training drivers, benchmark
# suites and reports as the later pieces land.
quadnav_embed_text(LOCAL_YAML_SRC local_yaml ${PROJECT_SOURCE_DIR}/deploy/local.yaml)

add_library(quadnav_orchestrator STATIC
  src/launch_set.cpp
  src/plot.cpp
  src/progress.cpp
  src/train_commands.cpp
  src/scene_commands.cpp
  src/supervisor.cpp
  ${LOCAL_YAML_SRC})
target_include_directories(quadnav_orchestrator PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(quadnav_orchestrator PUBLIC quadnav_services quadnav_sim quadnav_learning CLI11::CLI11 PRIVATE quadnav_options)

add_executable(quadnav src/main.cpp)
target_compile_definitions(quadnav PRIVATE QUADNAV_VERSION="${PROJECT_VERSION}")
target_link_libraries(quadnav PRIVATE quadnav_orchestrator quadnav_options)
