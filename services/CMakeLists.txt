# The runtime every quadnav process shares.
quadnav_embed_text(LOOPBACK_XML_SRC loopback_xml ${PROJECT_SOURCE_DIR}/deploy/cyclonedds/loopback.xml)
quadnav_embed_text(SHM_XML_SRC shm_xml ${PROJECT_SOURCE_DIR}/deploy/cyclonedds/shm.xml)

find_package(PkgConfig REQUIRED)
pkg_check_modules(SYSTEMD REQUIRED IMPORTED_TARGET libsystemd)

add_library(quadnav_services STATIC
  src/clock.cpp
  src/config.cpp
  src/dds.cpp
  src/dds_config.cpp
  src/domain_lock.cpp
  src/health.cpp
  src/logging.cpp
  src/qos.cpp
  src/service_app.cpp
  src/shutdown.cpp
  src/validate.cpp
  ${LOOPBACK_XML_SRC}
  ${SHM_XML_SRC})
target_include_directories(quadnav_services PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(quadnav_services
  PUBLIC quadnav_idl CycloneDDS::ddsc yaml-cpp spdlog::spdlog fmt::fmt CLI11::CLI11 Threads::Threads
  PRIVATE PkgConfig::SYSTEMD quadnav_options)

# Crash-safe files of Protobuf records (experience buffers, episode results). Kept apart from
# quadnav_services so that tools reading records need neither DDS nor the service frame.
add_library(quadnav_records STATIC src/record_file.cpp)
target_include_directories(quadnav_records PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(quadnav_records
  PUBLIC quadnav_records_proto
  PRIVATE fmt::fmt quadnav_options)
