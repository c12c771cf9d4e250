// The paper's split across computers, on one machine: each "host" is a network namespace made
// by the test (perception on the TX2, the controller on the Upboard, sim and orchestrator on a
// simulation host), joined by veth links to a bridge, with the LAN Cyclone config. Loopback is
// private to each namespace, so every sample between services crosses the links.
//   - one PointNav episode end to end through `quadnav bench --attach`;
//   - the TX2's link cut for 2 s: the robot stops safely, then walks on when the link returns.
// Needs root (CAP_NET_ADMIN) for `ip netns`; skipped, saying so, without it.

#include <fcntl.h>
#include <sched.h>
#include <unistd.h>

#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <deque>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <optional>
#include <sstream>
#include <thread>

#include "quadnav/services/dds.hpp"
#include "quadnav/services/dds_config.hpp"
#include "quadnav/services/logging.hpp"
#include "quadnav/services/record_file.hpp"
#include "quadnav/sim/scene_generator.hpp"
#include "quadnav/sim/scene_io.hpp"
#include "records.pb.h"
#include "test_support.hpp"

namespace quadnav {
namespace {

namespace fs = std::filesystem;
using testing::ChildProcess;
using testing::run_command;
using Clock = std::chrono::steady_clock;

const std::string kLanXml = std::string(QUADNAV_SOURCE_DIR) + "/deploy/cyclonedds/lan.xml";

std::string ip_tool() {
  for (const char* p : {"/usr/sbin/ip", "/sbin/ip", "/usr/bin/ip", "/bin/ip"}) {
    if (access(p, X_OK) == 0) return p;
  }
  return {};
}

// A bridged LAN of namespaced hosts; every namespace is deleted on destruction.
class NetnsLan final {
 public:
  NetnsLan() : ip_(ip_tool()), prefix_("qn" + std::to_string(getpid())) {}
  ~NetnsLan() {
    std::string out;
    for (auto it = namespaces_.rbegin(); it != namespaces_.rend(); ++it) {
      run_command({ip_, "netns", "del", *it}, &out);
    }
  }
  NetnsLan(const NetnsLan&) = delete;
  NetnsLan& operator=(const NetnsLan&) = delete;

  /// Makes the bridge; an empty string when it worked, else why not.
  std::string create() {
    if (ip_.empty()) return "no `ip` tool (package iproute2)";
    if (const std::string why = make_namespace(lan()); !why.empty()) return why;
    for (const std::vector<std::string>& args :
         {std::vector<std::string>{"link", "add", "br0", "type", "bridge"},
          {"link", "set", "br0", "up"}}) {
      if (const std::string why = in(lan(), args); !why.empty()) return why;
    }
    return {};
  }

  /// Adds host `name` at 10.77.0.<octet> behind its own link; its interface is eth0.
  std::string add_host(const std::string& name, int octet) {
    const std::string ns = host(name);
    if (const std::string why = make_namespace(ns); !why.empty()) return why;
    const std::string link = "v" + name;
    const std::string addr = "10.77.0." + std::to_string(octet) + "/24";
    const std::vector<std::pair<std::string, std::vector<std::string>>> steps = {
        {lan(), {"link", "add", link, "type", "veth", "peer", "name", "eth0", "netns", ns}},
        {lan(), {"link", "set", link, "master", "br0", "up"}},
        {ns, {"link", "set", "lo", "up"}},
        {ns, {"addr", "add", addr, "dev", "eth0"}},
        {ns, {"link", "set", "eth0", "up"}},
        {ns, {"route", "add", "224.0.0.0/4", "dev", "eth0"}},
    };
    for (const auto& [where, args] : steps) {
      if (const std::string why = in(where, args); !why.empty()) return why;
    }
    return {};
  }

  /// Takes host `name`'s link down or up (the cable pulled out or plugged back).
  void set_link(const std::string& name, bool up) {
    EXPECT_EQ(in(lan(), {"link", "set", "v" + name, up ? "up" : "down"}), "");
  }

  /// Bytes the bridge received from host `name`.
  uint64_t bytes_from(const std::string& name) {
    std::string out;
    run_command({ip_, "-n", lan(), "-s", "link", "show", "v" + name}, &out);
    // "RX:  bytes packets ..." then the numbers on the next line
    std::istringstream lines(out);
    std::string line;
    while (std::getline(lines, line)) {
      if (line.find("RX:") != std::string::npos && std::getline(lines, line)) {
        return std::strtoull(line.c_str(), nullptr, 10);
      }
    }
    return 0;
  }

  std::string host(const std::string& name) const { return prefix_ + name; }

  /// argv that runs `argv` inside host `name`.
  std::vector<std::string> exec_in(const std::string& name, std::vector<std::string> argv) const {
    std::vector<std::string> full{ip_, "netns", "exec", host(name)};
    full.insert(full.end(), argv.begin(), argv.end());
    return full;
  }

 private:
  std::string lan() const { return prefix_ + "lan"; }

  std::string make_namespace(const std::string& ns) {
    std::string out;
    if (run_command({ip_, "netns", "add", ns}, &out) != 0) {
      return "`ip netns add " + ns + "` failed (needs root with CAP_NET_ADMIN): " + out;
    }
    namespaces_.push_back(ns);
    return {};
  }

  std::string in(const std::string& ns, const std::vector<std::string>& args) {
    std::vector<std::string> argv{ip_, "-n", ns};
    argv.insert(argv.end(), args.begin(), args.end());
    std::string out;
    if (run_command(argv, &out) != 0) {
      std::string cmd;
      for (const auto& a : argv) cmd += a + " ";
      return cmd + ": " + out;
    }
    return {};
  }

  std::string ip_;
  std::string prefix_;
  std::vector<std::string> namespaces_;
};

// Moves the calling thread into a namespaced host for its lifetime; DDS participants made
// meanwhile keep that host's sockets after it ends.
class InHost final {
 public:
  explicit InHost(const std::string& ns)
      : self_(open("/proc/thread-self/ns/net", O_RDONLY | O_CLOEXEC)) {
    const int target = open(("/run/netns/" + ns).c_str(), O_RDONLY | O_CLOEXEC);
    ok_ = self_ >= 0 && target >= 0 && setns(target, CLONE_NEWNET) == 0;
    if (target >= 0) close(target);
  }
  ~InHost() {
    if (ok_) setns(self_, CLONE_NEWNET);
    if (self_ >= 0) close(self_);
  }
  InHost(const InHost&) = delete;
  InHost& operator=(const InHost&) = delete;
  bool ok() const { return ok_; }

 private:
  int self_;
  bool ok_ = false;
};

std::string net_namespace_of(pid_t pid) {
  std::error_code ec;
  return fs::read_symlink("/proc/" + std::to_string(pid) + "/ns/net", ec).string();
}

fs::path write_file(const fs::path& path, const std::string& text) {
  std::ofstream(path) << text;
  return path;
}

const std::map<std::string, std::string> kEnv = {{"QUADNAV_DDS_INTERFACE", "eth0"}};

std::vector<std::string> service(const std::string& exe, uint32_t domain, const fs::path& config) {
  return {exe,        "--domain",      std::to_string(domain), "--dds-config", kLanXml,
          "--config", config.string(), "--log-level",          "info"};
}

// the robot's three computers on one LAN: tx2, upb (the Upboard) and sim
class MultiHost : public ::testing::Test {
 protected:
  void SetUp() override {
    if (const std::string why = lan.create(); !why.empty()) {
      GTEST_SKIP() << "network namespaces are not available: " << why;
    }
    ASSERT_EQ(lan.add_host("tx2", 2), "");
    ASSERT_EQ(lan.add_host("upb", 3), "");
    ASSERT_EQ(lan.add_host("sim", 4), "");
  }
  NetnsLan lan;
  testing::TempDir dir;
};

TEST_F(MultiHost, OneEpisodeAcrossTx2UpboardAndSimHost) {
  const fs::path& d = dir.path();
  const uint32_t domain = testing::domains::kMultiHostEpisode;
  const fs::path sim_cfg = write_file(d / "sim.yaml",
                                      "mode: lockstep\nclock: sim\nautostart: false\n"
                                      "lockstep_timeout_ms: 3000\nnav_latency_ms: 12\n"
                                      "foothold_latency_ms: 8\n");
  const fs::path ctl_cfg =
      write_file(d / "controller.yaml", "clock: sim\nestimator: ground_truth\n");
  const fs::path per_cfg = write_file(d / "perception.yaml",
                                      "clock: sim\nnav_enabled: true\nfoothold_enabled: true\n"
                                      "foothold_mode: policy\n");
  ChildProcess perception(lan.exec_in("tx2", service(PERCEPTION_SERVICE_EXE, domain, per_cfg)),
                          kEnv, (d / "perception.log").string());
  ChildProcess controller(lan.exec_in("upb", service(CONTROLLER_SERVICE_EXE, domain, ctl_cfg)),
                          kEnv, (d / "controller.log").string());
  ChildProcess sim(lan.exec_in("sim", service(SIM_SERVICE_EXE, domain, sim_cfg)), kEnv,
                   (d / "sim.log").string());

  // scene 1003 task 0: a short, reachable goal
  std::string output;
  const fs::path out = d / "bench";
  const int code = run_command(
      lan.exec_in("sim",
                  {QUADNAV_EXE, "bench", "--suite", "table2", "--attach", "--policy", "ours",
                   "--scene-type", "static", "--episodes", "1", "--seeds", "1003", "--first-domain",
                   std::to_string(domain), "--dds-config", kLanXml, "--out", out.string()}),
      &output, kEnv, std::chrono::seconds(240));
  ASSERT_EQ(code, 0) << output << "\n--- perception:\n"
                     << testing::read_text(d / "perception.log") << "\n--- controller:\n"
                     << testing::read_text(d / "controller.log") << "\n--- sim:\n"
                     << testing::read_text(d / "sim.log");
  const auto eps = records::read_all<records::EpisodeRecord>((out / "episodes.qnrec").string(),
                                                             records::kEpisodes);
  ASSERT_EQ(eps.size(), 1u);
  EXPECT_NE(eps[0].outcome(), "failed") << eps[0].reason();
  EXPECT_GT(eps[0].path_m(), 0.5) << "the robot did not walk";

  // three hosts, none of them this test's, and the services' traffic went over the links
  const std::string here = net_namespace_of(getpid());
  const std::string tx2 = net_namespace_of(perception.pid());
  const std::string upb = net_namespace_of(controller.pid());
  const std::string simns = net_namespace_of(sim.pid());
  EXPECT_NE(tx2, here);
  EXPECT_NE(tx2, upb);
  EXPECT_NE(upb, simns);
  EXPECT_NE(tx2, simns);
  EXPECT_GT(lan.bytes_from("tx2"), 100'000u) << "perception's answers did not cross the LAN";
  EXPECT_GT(lan.bytes_from("upb"), 1'000'000u) << "joint commands did not cross the LAN";
  EXPECT_GT(lan.bytes_from("sim"), 1'000'000u) << "frames and joint states did not cross";
}

TEST_F(MultiHost, Tx2LinkCutFor2sStopsTheRobotSafelyThenItWalksOn) {
  const fs::path& d = dir.path();
  const uint32_t domain = testing::domains::kMultiHostLinkCut;
  // an open floor, the sim in real time: 2 s of cut link are 2 s of robot time
  sim::StraightPathOptions open_floor;
  open_floor.length_m = 10.0;
  open_floor.objects = 0;
  sim::write_scene(sim::generate_straight_path_scene(open_floor), d / "floor.yaml");
  const fs::path sim_cfg = write_file(
      d / "sim.yaml",
      "mode: realtime\nclock: sim\nautostart: true\nscene: " + (d / "floor.yaml").string() + "\n");
  const fs::path ctl_cfg =
      write_file(d / "controller.yaml", "clock: sim\nestimator: ground_truth\n");
  const fs::path com_cfg = write_file(d / "com.yaml", "clock: sim\nv_forward_mps: 0.3\n");

  // this test watches from the sim host, whose link stays up
  setenv("QUADNAV_DDS_INTERFACE", "eth0", 1);
  std::optional<services::Participant> p;
  {
    InHost in_sim(lan.host("sim"));
    ASSERT_TRUE(in_sim.ok()) << "cannot enter the sim host's namespace";
    p.emplace(domain, services::resolve_dds_config(kLanXml));
  }
  services::Logger log = services::make_logger("multihost", spdlog::level::warn);
  services::RejectLog rejects(log);
  services::Topic<msg::GroundTruth> truth_t(*p);
  services::Reader<msg::GroundTruth> truth_r(*p, truth_t, &rejects);

  ChildProcess com(lan.exec_in("tx2", service(COM_SOURCE_EXE, domain, com_cfg)), kEnv,
                   (d / "com.log").string());
  ChildProcess controller(lan.exec_in("upb", service(CONTROLLER_SERVICE_EXE, domain, ctl_cfg)),
                          kEnv, (d / "controller.log").string());
  ChildProcess sim(lan.exec_in("sim", service(SIM_SERVICE_EXE, domain, sim_cfg)), kEnv,
                   (d / "sim.log").string());
  auto logs = [&] {
    return "\n--- com_source:\n" + testing::read_text(d / "com.log") + "\n--- controller:\n" +
           testing::read_text(d / "controller.log") + "\n--- sim:\n" +
           testing::read_text(d / "sim.log");
  };

  // forward speed over the last 0.5 s of sim time, lowest body height seen
  struct Sample {
    double t_s;
    double x_m;
  };
  std::deque<Sample> recent;
  double min_height_m = 1.0;
  auto pump = [&] {
    msg::GroundTruth gt{};
    while (truth_r.take(gt)) {
      const double t = static_cast<double>(gt.header.stamp_ns) * 1e-9;
      recent.push_back({t, gt.p_world_m[0]});
      while (recent.size() > 2 && recent.front().t_s < t - 0.5) recent.pop_front();
      if (t > 1.0) min_height_m = std::min(min_height_m, gt.p_world_m[2]);
    }
  };
  auto speed = [&] {
    if (recent.size() < 2 || recent.back().t_s - recent.front().t_s < 0.4) return std::nan("");
    return (recent.back().x_m - recent.front().x_m) / (recent.back().t_s - recent.front().t_s);
  };
  auto wait_speed = [&](auto pred, std::chrono::seconds timeout) {
    return testing::wait_until(
        [&] {
          pump();
          const double v = speed();
          return std::isfinite(v) && pred(v);
        },
        timeout);
  };

  ASSERT_TRUE(wait_speed([](double v) { return v > 0.15; }, std::chrono::seconds(60)))
      << "the robot never walked at the commanded 0.3 m/s; speed " << speed() << logs();
  // Robot time is what matters: on a loaded machine the real-time sim can fall behind the
  // wall clock, so the cut lasts 2 s of both, and the stop is timed in sim time.
  auto sim_now = [&] { return recent.empty() ? 0.0 : recent.back().t_s; };
  lan.set_link("tx2", false);
  const auto cut = Clock::now();
  pump();
  const double cut_sim_s = sim_now();
  // the controller's command deadline (0.5 s) then a deceleration to a stand
  const bool stopped =
      testing::wait_until(
          [&] {
            pump();
            const double v = speed();
            return (std::isfinite(v) && std::abs(v) < 0.05) || sim_now() > cut_sim_s + 2.0;
          },
          std::chrono::seconds(20)) &&
      std::abs(speed()) < 0.05;
  const double stop_s = sim_now() - cut_sim_s;
  testing::wait_until(
      [&] {
        pump();
        return Clock::now() >= cut + std::chrono::seconds(2) && sim_now() >= cut_sim_s + 2.0;
      },
      std::chrono::seconds(20));
  const double speed_at_end_of_cut = speed();
  lan.set_link("tx2", true);
  const auto back = Clock::now();
  std::cout << "link cut: stopped after " << stop_s << " s of robot time, " << speed_at_end_of_cut
            << " m/s at the end of the cut (" << std::chrono::duration<double>(back - cut).count()
            << " s of wall time)\n";
  EXPECT_TRUE(stopped) << "still at " << speed() << " m/s 2 s after the link was cut" << logs();
  EXPECT_LT(std::abs(speed_at_end_of_cut), 0.05);
  EXPECT_LT(stop_s, 2.0);
  EXPECT_TRUE(wait_speed([](double v) { return v > 0.15; }, std::chrono::seconds(15)))
      << "the robot did not walk again after the link came back; speed " << speed() << logs();
  std::cout << "link back: walking at " << speed() << " m/s after "
            << std::chrono::duration<double>(Clock::now() - back).count() << " s\n";
  EXPECT_GT(min_height_m, 0.15) << "the body went down: the robot fell" << logs();
}

}  // namespace
}  // namespace quadnav
