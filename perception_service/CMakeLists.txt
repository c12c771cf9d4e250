# perception_service: the learned half. `quadnav_nets` holds libtorch behind a torch-free header
# (nets.hpp), so only nets.cpp pays libtorch's compile time.
find_package(Torch REQUIRED)
find_package(BLAS REQUIRED)

# The frozen nets the policies decide with: libtorch-free, on BLAS (frozen_net.hpp).
add_library(quadnav_frozen_net STATIC src/frozen_net.cpp)
target_include_directories(quadnav_frozen_net PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(quadnav_frozen_net PUBLIC fmt::fmt ${BLAS_LIBRARIES} PRIVATE quadnav_options)

add_library(quadnav_nets STATIC src/nets.cpp src/checkpoint_meta.cpp)
target_include_directories(quadnav_nets PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_include_directories(quadnav_nets SYSTEM PRIVATE ${TORCH_INCLUDE_DIRS})
target_link_libraries(quadnav_nets PUBLIC fmt::fmt quadnav_frozen_net PRIVATE torch quadnav_options quadnav_git_commit)


# What trains the policies in-process: the navigation environment and PPO, the foothold data
# collection (Algorithm 1). Torch-free apart from linking quadnav_nets.
# The walking rig and its collector without libtorch: the foothold trainer's counterfactual
# copies are forked from `foothold_rig`, a process small enough that a fork costs half of one
# of quadnav's (docs/perception.md, "Counterfactual labels").
add_library(quadnav_foothold_rig STATIC src/foothold_collector.cpp src/foothold_rig.cpp
  src/nav_env.cpp src/nav_unstick.cpp src/walking_rig.cpp)
target_include_directories(quadnav_foothold_rig PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(quadnav_foothold_rig PUBLIC quadnav_sim quadnav_controller
  quadnav_records PRIVATE quadnav_options)

add_executable(foothold_rig src/foothold_rig_main.cpp)
target_link_libraries(foothold_rig PRIVATE quadnav_foothold_rig quadnav_options)

add_library(quadnav_learning STATIC src/foothold_learning.cpp src/foothold_rl.cpp src/nav_training.cpp
  src/heuristic_foothold.cpp src/policies.cpp)
target_include_directories(quadnav_learning PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(quadnav_learning PUBLIC quadnav_nets quadnav_foothold_rig quadnav_sim
  quadnav_controller quadnav_records PRIVATE quadnav_options)
add_dependencies(quadnav_learning foothold_rig)

add_executable(perception_service src/main.cpp)
target_link_libraries(perception_service PRIVATE quadnav_learning quadnav_services quadnav_options)

# the shipped policies (models/README.md says how each was trained) sit next to the binaries,
# as an install lays them out; copied on every build so a retrained model is picked up
add_custom_target(quadnav_models ALL
  COMMAND ${CMAKE_COMMAND} -E copy_directory ${CMAKE_CURRENT_SOURCE_DIR}/models
          ${CMAKE_BINARY_DIR}/share/quadnav/models)
# perception_service loads them at start (and with --check): building it alone brings them too
add_dependencies(perception_service quadnav_models)
