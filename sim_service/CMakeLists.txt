add_executable(sim_service src/main.cpp)
target_link_libraries(sim_service PRIVATE quadnav_services quadnav_options)
