// perception_service: the learned policies; for now the service frame alone.

#include "quadnav/services/service_app.hpp"

int main(int argc, char** argv) {
  return quadnav::services::run_frame_only(
      argc, argv,
      {"perception_service",
       "perception_service: navigation policy (front depth -> COM command) and foothold policy "
       "(foothold gray -> offset).\n"
       "This build runs the service frame only: it joins DDS, publishes health on 'health' and "
       "stops cleanly on SIGINT/SIGTERM. It publishes no commands yet."},
      "service frame only");
}
