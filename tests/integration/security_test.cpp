// DDS Security as the robot deploys it (deploy/security/make-certs): controller_service on its
// secure config accepts cmd/com_velocity from a participant holding a certificate and
// permissions from the same CAs, and ignores (without crashing) a participant without security
// and one whose certificate another CA signed.
//
// Acceptance is seen in what the controller does with a command: without one it stands (every
// leg in contact in state/estimate), with one it trots (legs in swing). The test process is the
// stand-in simulator (the "sim" identity): it feeds joint states and ground truth and reads the
// estimates. The commands come from security_peer processes, as each needs its own DDS config.

#include <gtest/gtest.h>

#include <chrono>
#include <csignal>
#include <fstream>
#include <string>
#include <thread>

#include "quadnav/services/dds.hpp"
#include "quadnav/services/logging.hpp"
#include "test_support.hpp"

namespace quadnav {
namespace {

using namespace services;
using std::chrono::milliseconds;
using std::chrono::seconds;

const std::string kSourceDir = QUADNAV_SOURCE_DIR;

/// Runs make-certs into `out` for the test's participants, on the loopback network.
void make_certs(const std::filesystem::path& out) {
  std::string output;
  const int code = testing::run_command(
      {kSourceDir + "/deploy/security/make-certs", "--out", out.string(), "--domain", "117-119",
       "--days", "2", "--base", kSourceDir + "/deploy/cyclonedds/loopback.xml", "perception",
       "controller", "sim"},
      &output);
  ASSERT_EQ(code, 0) << output;
}

/// What the estimates showed over a while: how many came, and how many had a leg in swing.
struct Gait {
  int estimates = 0;
  int swinging = 0;
};

/// controller_service on its secure config, fed by this process as the simulator.
class SecureController final {
 public:
  SecureController(uint32_t domain, const std::filesystem::path& dir)
      : dir_(dir),
        certs_(dir / "certs"),
        log_(make_logger("security_test", spdlog::level::warn)),
        rejects_(log_) {
    make_certs(certs_);
    const auto ctl_cfg = dir / "controller.yaml";
    std::ofstream(ctl_cfg) << "estimator: ground_truth\n";
    controller_ = std::make_unique<testing::ChildProcess>(
        std::vector<std::string>{CONTROLLER_SERVICE_EXE, "--domain", std::to_string(domain),
                                 "--dds-config", config("controller").string(), "--config",
                                 ctl_cfg.string(), "--log-level", "info"},
        std::map<std::string, std::string>{}, controller_log().string());
    participant_ =
        std::make_unique<Participant>(domain, testing::read_text(config("sim").string()));
    js_t_ = std::make_unique<Topic<msg::JointState>>(*participant_);
    gt_t_ = std::make_unique<Topic<msg::GroundTruth>>(*participant_);
    est_t_ = std::make_unique<Topic<msg::StateEstimate>>(*participant_);
    const HeaderStamp stamp{"test-sim", nullptr};
    js_w_ = std::make_unique<Writer<msg::JointState>>(*participant_, *js_t_, stamp);
    gt_w_ = std::make_unique<Writer<msg::GroundTruth>>(*participant_, *gt_t_, stamp);
    est_r_ = std::make_unique<Reader<msg::StateEstimate>>(*participant_, *est_t_, &rejects_);
    js_.joint_count = msg::kNumJoints;
    gt_.p_world_m[2] = 0.29;
    gt_.quat_world_body[0] = 1.0;
  }

  ~SecureController() {
    if (controller_->running()) controller_->signal(SIGTERM);
  }

  /// The secure Cyclone config make-certs wrote for participant `name`.
  std::filesystem::path config(const std::string& name) const {
    return certs_ / ("cyclonedds-secure-" + name + ".xml");
  }
  std::filesystem::path controller_log() const { return dir_ / "controller.log"; }
  testing::ChildProcess& process() { return *controller_; }

  /// Feeds the controller at about 500 Hz (wall clock stamps) for `duration`, or until
  /// `until` holds, and tells what its estimates showed meanwhile.
  Gait feed(milliseconds duration, const std::function<bool()>& until = {}) {
    Gait g;
    const auto end = std::chrono::steady_clock::now() + duration;
    msg::StateEstimate e{};
    while (std::chrono::steady_clock::now() < end && !(until && until())) {
      js_.tick = ++tick_;
      gt_.tick = tick_;
      js_w_->publish(js_);
      gt_w_->publish(gt_);
      while (est_r_->take(e)) {
        ++g.estimates;
        if (!(e.contact[0] && e.contact[1] && e.contact[2] && e.contact[3])) ++g.swinging;
      }
      std::this_thread::sleep_for(milliseconds(2));
    }
    return g;
  }

  /// Feeds it until its estimates show it standing (0.3 s with every leg in contact).
  bool wait_standing(milliseconds timeout) {
    const auto end = std::chrono::steady_clock::now() + timeout;
    while (std::chrono::steady_clock::now() < end) {
      const Gait g = feed(milliseconds(300));
      if (g.estimates >= 10 && g.swinging == 0) return true;
    }
    return false;
  }

 private:
  std::filesystem::path dir_;
  std::filesystem::path certs_;
  Logger log_;
  RejectLog rejects_;
  std::unique_ptr<testing::ChildProcess> controller_;
  std::unique_ptr<Participant> participant_;
  std::unique_ptr<Topic<msg::JointState>> js_t_;
  std::unique_ptr<Topic<msg::GroundTruth>> gt_t_;
  std::unique_ptr<Topic<msg::StateEstimate>> est_t_;
  std::unique_ptr<Writer<msg::JointState>> js_w_;
  std::unique_ptr<Writer<msg::GroundTruth>> gt_w_;
  std::unique_ptr<Reader<msg::StateEstimate>> est_r_;
  msg::JointState js_{};
  msg::GroundTruth gt_{};
  uint64_t tick_ = 0;
};

/// A security_peer publishing 0.3 m/s forward for 3 s with `dds_config`, while `ctl` is
/// fed; returns what the controller did meanwhile and puts the peer's output in `peer_log`.
Gait command_from(SecureController& ctl, uint32_t domain, const std::string& dds_config,
                  const std::filesystem::path& log_path, std::string* peer_log) {
  testing::ChildProcess peer(
      {SECURITY_PEER_EXE, "--domain", std::to_string(domain), "--dds-config", dds_config, "--name",
       "test-nav", "--seconds", "3", "--log-level", "warn"},
      {}, log_path.string());
  const Gait g = ctl.feed(seconds(30), [&] { return !peer.running(); });
  int status = -1;
  EXPECT_TRUE(peer.wait_exit(seconds(5), &status));
  EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << "security_peer status " << status;
  *peer_log = testing::read_text(log_path);
  return g;
}

/// The certified peer's commands make the standing controller trot: the observable works.
void expect_accepted(SecureController& ctl, uint32_t domain, const std::filesystem::path& dir) {
  ASSERT_TRUE(ctl.wait_standing(seconds(10))) << "the controller does not stand before";
  std::string peer_log;
  const Gait g = command_from(ctl, domain, ctl.config("perception").string(),
                              dir / "perception.log", &peer_log);
  EXPECT_GT(g.estimates, 100) << "the controller published few estimates";
  EXPECT_GT(g.swinging, 50) << "the controller did not trot on the certified participant's "
                               "commands; peer: "
                            << peer_log << "\ncontroller:\n"
                            << testing::read_text(ctl.controller_log());
  EXPECT_NE(peer_log.find("matched at most 1 reader"), std::string::npos) << peer_log;
}

/// A rejected peer's commands leave the controller standing, and it keeps running.
void expect_ignored(SecureController& ctl, uint32_t domain, const std::string& dds_config,
                    const std::filesystem::path& log_path) {
  std::string peer_log;
  const Gait g = command_from(ctl, domain, dds_config, log_path, &peer_log);
  EXPECT_GT(g.estimates, 100) << "the controller published few estimates";
  EXPECT_EQ(g.swinging, 0) << "the controller trotted on a rejected participant's commands";
  // the peer did run and publish; it just never matched the controller's reader
  EXPECT_NE(peer_log.find("published"), std::string::npos) << peer_log;
  EXPECT_NE(peer_log.find("matched at most 0 reader"), std::string::npos) << peer_log;
  EXPECT_TRUE(ctl.process().running()) << testing::read_text(ctl.controller_log());
}

/// Stops the controller as systemd would: it must end cleanly after everything it saw.
void expect_clean_stop(SecureController& ctl) {
  ctl.process().signal(SIGTERM);
  int status = -1;
  ASSERT_TRUE(ctl.process().wait_exit(seconds(10), &status));
  EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0)
      << "controller status " << status << "\n"
      << testing::read_text(ctl.controller_log());
}

TEST(Security, ControllerAcceptsCommandsFromACertifiedParticipant) {
  const uint32_t domain = testing::domains::kSecurity;
  testing::TempDir dir;
  SecureController ctl(domain, dir.path());
  ASSERT_TRUE(ctl.wait_standing(seconds(20))) << testing::read_text(ctl.controller_log());
  expect_accepted(ctl, domain, dir.path());
  // the commands stopped: past the deadline it stands again
  EXPECT_TRUE(ctl.wait_standing(seconds(10)));
  expect_clean_stop(ctl);
}

TEST(Security, ControllerIgnoresAParticipantWithoutSecurity) {
  const uint32_t domain = testing::domains::kSecurityUnauthenticated;
  testing::TempDir dir;
  SecureController ctl(domain, dir.path());
  ASSERT_TRUE(ctl.wait_standing(seconds(20))) << testing::read_text(ctl.controller_log());
  expect_ignored(ctl, domain, "loopback", dir.path() / "plain.log");
  expect_accepted(ctl, domain, dir.path());
  expect_clean_stop(ctl);
}

TEST(Security, ControllerIgnoresACertificateFromAnotherCa) {
  const uint32_t domain = testing::domains::kSecurityOtherCa;
  testing::TempDir dir;
  SecureController ctl(domain, dir.path());
  // the same names and the same kind of documents from a second run with its own CAs
  const auto foreign = dir.path() / "foreign-certs";
  make_certs(foreign);
  // a second run that shares the robot's permissions CA, so its governance and permissions
  // are genuine and only the identity certificate's CA is wrong
  const auto forged = dir.path() / "forged-certs";
  std::filesystem::create_directories(forged);
  for (const char* f : {"permissions_ca.pem", "permissions_ca.key"}) {
    std::filesystem::copy_file(dir.path() / "certs" / f, forged / f);
  }
  make_certs(forged);
  ASSERT_TRUE(ctl.wait_standing(seconds(20))) << testing::read_text(ctl.controller_log());
  expect_ignored(ctl, domain, (foreign / "cyclonedds-secure-perception.xml").string(),
                 dir.path() / "foreign.log");
  expect_ignored(ctl, domain, (forged / "cyclonedds-secure-perception.xml").string(),
                 dir.path() / "forged.log");
  expect_accepted(ctl, domain, dir.path());
  expect_clean_stop(ctl);
}

}  // namespace
}  // namespace quadnav
