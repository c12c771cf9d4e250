# GoogleTest suites, run by ctest. Each DDS test owns a domain id (support/test_support.hpp)
# and runs on the loopback configuration, so suites can run in parallel.

add_library(quadnav_test_support STATIC support/test_support.cpp)
target_include_directories(quadnav_test_support PUBLIC support)
target_link_libraries(quadnav_test_support PUBLIC quadnav_services GTest::gtest GTest::gmock
  PRIVATE quadnav_options)

add_executable(topic_echo support/topic_echo.cpp)
target_link_libraries(topic_echo PRIVATE quadnav_services quadnav_test_support quadnav_options)
add_executable(com_source support/com_source.cpp)
target_link_libraries(com_source PRIVATE quadnav_services quadnav_options)
add_executable(stall_service support/stall_service.cpp)
target_link_libraries(stall_service PRIVATE quadnav_services quadnav_options)

set(QUADNAV_TEST_EXES
  TOPIC_ECHO_EXE="$<TARGET_FILE:topic_echo>"
  COM_SOURCE_EXE="$<TARGET_FILE:com_source>"
  STALL_SERVICE_EXE="$<TARGET_FILE:stall_service>"
  SIM_SERVICE_EXE="$<TARGET_FILE:sim_service>"
  CONTROLLER_SERVICE_EXE="$<TARGET_FILE:controller_service>"
  PERCEPTION_SERVICE_EXE="$<TARGET_FILE:perception_service>"
  QUADNAV_EXE="$<TARGET_FILE:quadnav>"
  STAND_CONTROLLER_EXE="$<TARGET_FILE:stand_controller>")

# quadnav_test(NAME SOURCES... [LIBS libs...] [DEPENDS targets...] [TIMEOUT seconds] [TORCH])
# TORCH: the suite runs libtorch (labelled `torch`; `make sanitize` leaves those out, as
# libtorch itself is not built with the sanitizers)
function(quadnav_test name)
  cmake_parse_arguments(T "TORCH" "TIMEOUT" "SOURCES;LIBS;DEPENDS" ${ARGN})
  set(labels "")
  if(T_TORCH)
    set(labels torch)
  endif()
  if(NOT T_TIMEOUT)
    set(T_TIMEOUT 120)
  endif()
  add_executable(${name} ${T_SOURCES})
  target_link_libraries(${name} PRIVATE quadnav_test_support GTest::gtest_main ${T_LIBS} quadnav_options)
  target_compile_definitions(${name} PRIVATE ${QUADNAV_TEST_EXES})
  if(T_DEPENDS)
    add_dependencies(${name} ${T_DEPENDS})
  endif()
  gtest_discover_tests(${name}
    PROPERTIES ENVIRONMENT "CYCLONEDDS_URI=file://${PROJECT_SOURCE_DIR}/deploy/cyclonedds/loopback.xml"
    TIMEOUT ${T_TIMEOUT}
    LABELS "${labels}"
    DISCOVERY_TIMEOUT 30)
endfunction()

quadnav_test(services_config_test SOURCES services/config_test.cpp)
quadnav_test(services_validate_test SOURCES services/validate_test.cpp)
quadnav_test(services_runtime_test SOURCES services/runtime_test.cpp)
quadnav_test(services_dds_test SOURCES services/dds_test.cpp)
quadnav_test(services_record_file_test SOURCES services/record_file_test.cpp LIBS quadnav_records)
quadnav_test(orchestrator_launch_set_test SOURCES orchestrator/launch_set_test.cpp
  LIBS quadnav_orchestrator DEPENDS sim_service controller_service perception_service)
quadnav_test(orchestrator_plot_test SOURCES orchestrator/plot_test.cpp LIBS quadnav_orchestrator)
quadnav_test(orchestrator_metrics_test SOURCES orchestrator/metrics_test.cpp LIBS quadnav_orchestrator)
quadnav_test(orchestrator_suites_test SOURCES orchestrator/suites_test.cpp LIBS quadnav_orchestrator)
quadnav_test(integration_roundtrip_test SOURCES integration/roundtrip_test.cpp DEPENDS topic_echo)
quadnav_test(integration_isolation_test SOURCES integration/isolation_test.cpp DEPENDS topic_echo)
quadnav_test(integration_service_lifecycle_test SOURCES integration/service_lifecycle_test.cpp
  DEPENDS sim_service controller_service perception_service)
quadnav_test(integration_launcher_test SOURCES integration/launcher_test.cpp
  DEPENDS quadnav sim_service controller_service perception_service stall_service)

quadnav_test(sim_robot_test SOURCES sim/robot_test.cpp LIBS quadnav_sim)
target_compile_definitions(sim_robot_test PRIVATE QUADNAV_TEST_DATA_DIR="${CMAKE_CURRENT_SOURCE_DIR}/sim/data")
quadnav_test(sim_renderer_test SOURCES sim/renderer_test.cpp LIBS quadnav_sim)
quadnav_test(sim_world_test SOURCES sim/sim_world_test.cpp LIBS quadnav_sim)
quadnav_test(sim_joint_commands_test SOURCES sim/joint_commands_test.cpp LIBS quadnav_sim)
quadnav_test(integration_sim_service_test SOURCES integration/sim_service_test.cpp
  LIBS quadnav_sim DEPENDS sim_service stand_controller)
quadnav_test(sim_scene_test SOURCES sim/scene_test.cpp LIBS quadnav_sim)
quadnav_test(integration_scene_cli_test SOURCES integration/scene_cli_test.cpp DEPENDS quadnav)

quadnav_test(controller_parts_test SOURCES controller/locomotion_parts_test.cpp LIBS quadnav_controller)
quadnav_test(controller_estimator_test SOURCES controller/estimator_test.cpp LIBS quadnav_controller)
quadnav_test(controller_mpc_test SOURCES controller/mpc_test.cpp LIBS quadnav_controller alglib)
target_include_directories(controller_mpc_test PRIVATE /usr/include/libalglib)
quadnav_test(controller_walking_test SOURCES controller/walking_test.cpp LIBS quadnav_controller quadnav_sim)
quadnav_test(integration_controller_service_test SOURCES integration/controller_service_test.cpp
  DEPENDS sim_service controller_service)

quadnav_test(perception_frozen_net_test SOURCES perception/frozen_net_test.cpp LIBS quadnav_frozen_net)
quadnav_test(perception_nets_test SOURCES perception/nets_test.cpp LIBS quadnav_learning TORCH)
quadnav_test(perception_learning_test SOURCES perception/learning_test.cpp LIBS quadnav_learning TORCH)
quadnav_test(perception_foothold_rig_test SOURCES perception/foothold_rig_test.cpp
  LIBS quadnav_foothold_rig DEPENDS foothold_rig)
quadnav_test(perception_nav_unstick_test SOURCES perception/nav_unstick_test.cpp
  LIBS quadnav_foothold_rig)
quadnav_test(perception_foothold_rl_test SOURCES perception/foothold_rl_test.cpp LIBS quadnav_learning TORCH)
quadnav_test(integration_perception_service_test SOURCES integration/perception_service_test.cpp
  LIBS quadnav_learning DEPENDS perception_service TORCH)
quadnav_test(integration_train_cli_test SOURCES integration/train_cli_test.cpp
  LIBS quadnav_records DEPENDS quadnav TORCH)
quadnav_test(integration_dds_nav_env_test SOURCES integration/dds_nav_env_test.cpp
  LIBS quadnav_orchestrator DEPENDS sim_service controller_service TORCH)
quadnav_test(integration_bench_test SOURCES integration/bench_test.cpp TIMEOUT 600 TORCH
  LIBS quadnav_records DEPENDS quadnav sim_service controller_service perception_service
  stall_service quadnav_models)
quadnav_test(integration_deploy_test SOURCES integration/deploy_test.cpp
  DEPENDS sim_service controller_service perception_service stall_service)
target_compile_definitions(integration_deploy_test PRIVATE QUADNAV_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

# DDS Security: certificates from deploy/security/make-certs, commands from security_peer
add_executable(security_peer integration/security_peer.cpp)
target_link_libraries(security_peer PRIVATE quadnav_services quadnav_options)
quadnav_test(integration_security_test SOURCES integration/security_test.cpp
  DEPENDS controller_service security_peer)
target_compile_definitions(integration_security_test PRIVATE
  QUADNAV_SOURCE_DIR="${PROJECT_SOURCE_DIR}" SECURITY_PEER_EXE="$<TARGET_FILE:security_peer>")

# hosts in network namespaces: the TX2 / Upboard / simulation host split over the LAN config
quadnav_test(integration_multihost_test SOURCES integration/multihost_test.cpp TIMEOUT 400 TORCH
  LIBS quadnav_records quadnav_sim
  DEPENDS quadnav sim_service controller_service perception_service com_source quadnav_models)
target_compile_definitions(integration_multihost_test PRIVATE QUADNAV_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

# faults: kill -9 of each service mid-benchmark under the launcher; a flood of bad frames
quadnav_test(integration_fault_test SOURCES integration/fault_test.cpp TIMEOUT 400 TORCH
  LIBS quadnav_records quadnav_sim
  DEPENDS quadnav sim_service controller_service perception_service com_source quadnav_models)

# deploy/compose without a Docker engine: generator drift, parse, wiring, each service's --check
add_test(NAME deploy_compose_check
  COMMAND ${PROJECT_SOURCE_DIR}/tests/deploy/compose_check $<TARGET_FILE_DIR:quadnav>)
set_tests_properties(deploy_compose_check PROPERTIES TIMEOUT 120 LABELS torch)
add_test(NAME deploy_compose_pinned_check
  COMMAND ${PROJECT_SOURCE_DIR}/tests/deploy/compose_pinned_check $<TARGET_FILE_DIR:quadnav>)
set_tests_properties(deploy_compose_pinned_check PROPERTIES TIMEOUT 120 LABELS torch)
