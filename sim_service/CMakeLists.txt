# sim_service: Bullet physics of the robot in procedural indoor scenes, cameras through Embree.

# Debian packages Bullet in single and double precision; quadnav uses double.
find_package(Bullet CONFIG REQUIRED)
add_library(quadnav_bullet INTERFACE)
target_include_directories(quadnav_bullet SYSTEM INTERFACE ${BULLET_ROOT_DIR}/include/bullet)
target_compile_definitions(quadnav_bullet INTERFACE BT_USE_DOUBLE_PRECISION)
target_link_libraries(quadnav_bullet INTERFACE BulletDynamics-float64 BulletCollision-float64 LinearMath-float64)

find_package(urdfdom REQUIRED)
find_package(embree 3 REQUIRED)
find_package(Eigen3 REQUIRED NO_MODULE)
find_package(PNG REQUIRED)

# The readers of robot and scene files (URDF, scene YAML), free of Bullet and Embree, so the
# fuzz targets (tests/fuzz) build them alone.
add_library(quadnav_sim_io STATIC
  src/robot_model.cpp
  src/scene_io.cpp)
target_include_directories(quadnav_sim_io PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include ${urdfdom_INCLUDE_DIRS})
target_link_libraries(quadnav_sim_io
  PUBLIC quadnav_services Eigen3::Eigen
  PRIVATE ${urdfdom_LIBRARIES} quadnav_options)
if(QUADNAV_FUZZ)
  return()
endif()

add_library(quadnav_sim STATIC
  src/image_io.cpp
  src/joint_commands.cpp
  src/occupancy.cpp
  src/physics.cpp
  src/renderer.cpp
  src/scene_generator.cpp
  src/sim_config.cpp
  src/sim_world.cpp)
target_include_directories(quadnav_sim PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
# scenes are the same bytes on every machine only without fused multiply-adds, which GCC
# contracts by default where the target has them (aarch64, x86-64 with -mfma)
set_source_files_properties(src/occupancy.cpp src/scene_generator.cpp
  PROPERTIES COMPILE_OPTIONS -ffp-contract=off)
target_link_libraries(quadnav_sim
  PUBLIC quadnav_sim_io quadnav_services Eigen3::Eigen quadnav_bullet
  PRIVATE embree PNG::PNG quadnav_options)
target_compile_definitions(quadnav_sim
  PUBLIC QUADNAV_ROBOTS_DIR="${CMAKE_CURRENT_SOURCE_DIR}/robots"
  PRIVATE QUADNAV_SOURCE_DATA_DIR="${CMAKE_CURRENT_SOURCE_DIR}")

# robots ship next to the binaries, as an install would lay them out
file(COPY robots DESTINATION ${CMAKE_BINARY_DIR}/share/quadnav)

add_executable(sim_service src/main.cpp)
target_link_libraries(sim_service PRIVATE quadnav_sim quadnav_services quadnav_options)

add_executable(stand_controller tools/stand_controller.cpp)
target_link_libraries(stand_controller PRIVATE quadnav_services quadnav_options)
