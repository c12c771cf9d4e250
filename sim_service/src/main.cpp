// sim_service: the simulated world; for now the service frame alone.

#include "quadnav/services/service_app.hpp"

int main(int argc, char** argv) {
  return quadnav::services::run_frame_only(
      argc, argv,
      {"sim_service",
       "sim_service: the simulated world (Bullet physics, procedural scenes, both cameras).\n"
       "This build runs the service frame only: it joins DDS, publishes health on 'health' and "
       "stops cleanly on SIGINT/SIGTERM. It publishes no sensor data yet."},
      "service frame only");
}
