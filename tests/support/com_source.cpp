// com_source: a test peer that stands in for the navigation policy on its host. It publishes a
// constant COM command (config keys v_forward_mps, yaw_rate_rad_s) at rate_hz, so a test of the
// network between hosts does not depend on what a trained policy decides.

#include <chrono>
#include <thread>

#include "quadnav/services/config.hpp"
#include "quadnav/services/dds.hpp"
#include "quadnav/services/service_app.hpp"

namespace {

using namespace quadnav;
using namespace quadnav::services;

class ComSourceBody final : public ServiceBody {
 public:
  void configure(const Config& config) override {
    v_forward_mps_ = config.get<double>("v_forward_mps", 0.3, Range<double>{-1.0, 1.0});
    yaw_rate_rad_s_ = config.get<double>("yaw_rate_rad_s", 0.0, Range<double>{-1.0, 1.0});
    rate_hz_ = config.get<double>("rate_hz", 20.0, Range<double>{1.0, 1000.0});
  }
  int run(ServiceContext& ctx) override {
    Topic<msg::ComCommand> topic(ctx.participant());
    Writer<msg::ComCommand> writer(ctx.participant(), topic, ctx.stamp());
    ctx.health().set_state(quadnav_msg_HEALTH_READY, "publishing a constant COM command");
    const auto period = std::chrono::duration<double>(1.0 / rate_hz_);
    while (!ctx.shutdown().requested()) {
      msg::ComCommand c{};
      c.v_forward_mps = v_forward_mps_;
      c.yaw_rate_rad_s = yaw_rate_rad_s_;
      writer.publish(c);
      std::this_thread::sleep_for(period);
    }
    return kExitOk;
  }

 private:
  double v_forward_mps_ = 0.3;
  double yaw_rate_rad_s_ = 0.0;
  double rate_hz_ = 20.0;
};

}  // namespace

int main(int argc, char** argv) {
  ComSourceBody body;
  return run_service(argc, argv,
                     {"com_source", "com_source: publishes a constant COM command (test peer)."},
                     body);
}
