// stall_service: a test peer whose main loop stops turning. It reports READY, beats its health
// loop ("work") every 20 ms for stall_after_ms, then sleeps without beating for stall_for_ms
// (0: until it is stopped), as a service stuck in a call would, while its health thread runs
// on. Then it beats again. Tests of what the health thread, the launcher and systemd make of
// a stalled loop run it.

#include <chrono>
#include <thread>

#include "quadnav/services/config.hpp"
#include "quadnav/services/service_app.hpp"

namespace {

using namespace quadnav;
using namespace quadnav::services;

class StallBody final : public ServiceBody {
 public:
  void configure(const Config& config) override {
    stall_after_ =
        std::chrono::milliseconds(config.get<int>("stall_after_ms", 1000, Range<int>{0, 600000}));
    stall_for_ =
        std::chrono::milliseconds(config.get<int>("stall_for_ms", 0, Range<int>{0, 600000}));
  }
  int run(ServiceContext& ctx) override {
    HealthReporter::Loop loop(ctx.health(), "work");
    ctx.health().set_state(quadnav_msg_HEALTH_READY, "working");
    const auto began = std::chrono::steady_clock::now();
    const auto stall_at = began + stall_after_;
    while (!ctx.shutdown().requested() && std::chrono::steady_clock::now() < stall_at) {
      loop.beat();
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    // stuck: no beat (a signal still ends it, so a test's stop is clean)
    const auto resume_at = std::chrono::steady_clock::now() + stall_for_;
    while (!ctx.shutdown().requested() &&
           (stall_for_.count() == 0 || std::chrono::steady_clock::now() < resume_at)) {
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    while (!ctx.shutdown().requested()) {
      loop.beat();
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    return kExitOk;
  }

 private:
  std::chrono::milliseconds stall_after_{1000};
  std::chrono::milliseconds stall_for_{0};
};

}  // namespace

int main(int argc, char** argv) {
  StallBody body;
  return run_service(argc, argv,
                     {"stall_service", "test peer: a service whose main loop stops turning"}, body);
}
