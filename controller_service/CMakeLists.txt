# controller_service: gait, footholds (eq. 4), swing, convex MPC, leg control, state estimation.
find_package(Eigen3 REQUIRED NO_MODULE)

add_library(quadnav_controller STATIC
  src/convex_mpc.cpp
  src/foothold.cpp
  src/gait.cpp
  src/leg_kinematics.cpp
  src/locomotion_controller.cpp
  src/qp_solver.cpp
  src/state_estimator.cpp
  src/velocity_smoother.cpp)
target_include_directories(quadnav_controller PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(quadnav_controller PUBLIC Eigen3::Eigen PRIVATE quadnav_options)

add_executable(controller_service src/main.cpp)
target_link_libraries(controller_service PRIVATE quadnav_controller quadnav_services quadnav_options)
