// controller_service: the locomotion controller; for now the service frame alone.

#include "quadnav/services/service_app.hpp"

int main(int argc, char** argv) {
  return quadnav::services::run_frame_only(
      argc, argv,
      {"controller_service",
       "controller_service: gait, foothold planning (eq. 4), convex MPC stance, leg control and "
       "state estimation.\n"
       "This build runs the service frame only: it joins DDS, publishes health on 'health' and "
       "stops cleanly on SIGINT/SIGTERM. It sends no joint commands yet."},
      "service frame only");
}
