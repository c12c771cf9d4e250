// security_peer: a test peer that publishes cmd/com_velocity at 100 Hz for --seconds and then
// says how many it wrote and how many readers it ever matched. It runs in the service frame, so
// --dds-config decides whether (and as whom) it authenticates: security_test runs it with the
// right certificate, with none and with one from another CA.

#include <algorithm>
#include <chrono>
#include <thread>

#include "quadnav/services/service_app.hpp"

namespace {

using namespace quadnav;
using namespace quadnav::services;

class SecurityPeer final : public ServiceBody {
 public:
  void add_flags(CLI::App& app) override {
    app.add_option("--seconds", seconds_, "how long to publish")->check(CLI::Range(0.1, 600.0));
    app.add_option("--v-forward-mps", v_forward_mps_, "the commanded forward speed");
  }
  void configure(const Config& config) override { (void)config; }

  int run(ServiceContext& ctx) override {
    Participant& p = ctx.participant();
    Topic<msg::ComCommand> com_t(p);
    Writer<msg::ComCommand> com_w(p, com_t, ctx.stamp());
    ctx.health().set_state(quadnav_msg_HEALTH_READY, "publishing commands");
    msg::ComCommand c{};
    c.v_forward_mps = v_forward_mps_;
    uint64_t written = 0;
    int matched = 0;
    const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds_);
    while (!ctx.shutdown().requested() && std::chrono::steady_clock::now() < end) {
      if (com_w.publish(c)) ++written;
      matched = std::max(matched, com_w.matched());
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    // the test reads this line: it proves the peer ran and published
    ctx.log()->warn("published {} commands on {}; matched at most {} reader(s)", written,
                    com_w.topic_name(), matched);
    return kExitOk;
  }

 private:
  double seconds_ = 3.0;
  double v_forward_mps_ = 0.3;
};

}  // namespace

int main(int argc, char** argv) {
  SecurityPeer body;
  return run_service(
      argc, argv,
      {"security_peer", "security_peer: publishes cmd/com_velocity for a while (test peer)."},
      body);
}
