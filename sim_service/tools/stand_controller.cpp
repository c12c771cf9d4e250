// stand_controller: the smallest controller sim_service can run against. It answers every
// sensor/joint_state with a cmd/joint for the same tick that holds the stand pose by joint PD.
// For sim tests and benches; the real controller is controller_service.

#include <memory>

#include "quadnav/services/service_app.hpp"

namespace {

using namespace quadnav;
using namespace quadnav::services;

class StandController final : public ServiceBody {
 public:
  void add_flags(CLI::App& app) override {
    app.add_option("--kp", kp_, "joint stiffness, N m / rad");
    app.add_option("--kd", kd_, "joint damping, N m s / rad");
  }
  void configure(const Config& config) override { (void)config; }
  int run(ServiceContext& ctx) override {
    Participant& p = ctx.participant();
    Topic<msg::JointState> state_t(p);
    Topic<msg::JointCommand> cmd_t(p);
    Reader<msg::JointState> reader(p, state_t, &ctx.rejects());
    Writer<msg::JointCommand> writer(p, cmd_t, ctx.stamp());
    WaitSet ws(p);
    ws.attach(reader);
    ws.attach(ctx.shutdown_guard());
    msg::JointCommand cmd{};
    cmd.joint_count = msg::kNumJoints;
    for (int leg = 0; leg < 4; ++leg) {
      cmd.q_des_rad[3 * leg + 1] = 0.8;
      cmd.q_des_rad[3 * leg + 2] = -1.6;
    }
    for (int j = 0; j < msg::kNumJoints; ++j) {
      cmd.kp_nm_rad[j] = kp_;
      cmd.kd_nm_s_rad[j] = kd_;
    }
    ctx.health().set_state(quadnav_msg_HEALTH_READY, "holding the stand pose");
    msg::JointState js{};
    HealthReporter::Loop loop(ctx.health(), "answer");
    while (!ctx.shutdown().requested()) {
      ws.wait(std::chrono::milliseconds(200));
      loop.beat();
      while (reader.take(js)) {
        cmd.tick = js.tick;
        writer.publish(cmd);
      }
    }
    return kExitOk;
  }

 private:
  double kp_ = 40.0;
  double kd_ = 1.0;
};

}  // namespace

int main(int argc, char** argv) {
  StandController body;
  return run_service(
      argc, argv,
      {"stand_controller",
       "stand_controller: answers each sensor/joint_state with a cmd/joint holding the stand pose "
       "(joint PD); publishes health. A test and bench peer for sim_service."},
      body);
}
