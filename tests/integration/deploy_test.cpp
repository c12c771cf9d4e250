// The robot's deployment: the systemd units install and pass `systemd-analyze verify` with no
// warning (unknown keys, missing executables), and a service started as systemd would start it
// tells systemd it is ready and feeds the watchdog.

#include <gtest/gtest.h>

#include <sys/socket.h>
#include <sys/un.h>
#include <unistd.h>

#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>

#include "test_support.hpp"

namespace quadnav {
namespace {

namespace fs = std::filesystem;

TEST(Systemd, UnitsInstallAndVerifyWithoutWarnings) {
  testing::TempDir dir;
  const fs::path units = dir.path() / "units";
  std::string out;
  ASSERT_EQ(testing::run_command(
                {std::string(QUADNAV_SOURCE_DIR) + "/deploy/systemd/install", "--bindir",
                 fs::path(SIM_SERVICE_EXE).parent_path().string(), "--unitdir", units.string(),
                 "--etcdir", (dir.path() / "etc").string(), "--no-reload"},
                &out),
            0)
      << out;
  EXPECT_TRUE(fs::exists(dir.path() / "etc" / "quadnav.env"));
  EXPECT_TRUE(fs::exists(dir.path() / "etc" / "cyclonedds-lan.xml"));
  EXPECT_TRUE(fs::exists(dir.path() / "etc" / "shm.xml"));
  // the configs the units name are installed too, and each passes its service's --check
  const fs::path bindir = fs::path(SIM_SERVICE_EXE).parent_path();
  for (const std::string service : {"perception", "controller", "sim"}) {
    const fs::path config = dir.path() / "etc" / (service + ".yaml");
    ASSERT_TRUE(fs::exists(config)) << config;
    EXPECT_EQ(testing::run_command({(bindir / (service + "_service")).string(), "--config",
                                    config.string(), "--check"},
                                   &out),
              0)
        << out;
  }
  // a config already there is kept
  {
    std::ofstream edited(dir.path() / "etc" / "controller.yaml");
    edited << "joint_gains: real\n";
  }
  ASSERT_EQ(testing::run_command({std::string(QUADNAV_SOURCE_DIR) + "/deploy/systemd/install",
                                  "--bindir", bindir.string(), "--unitdir", units.string(),
                                  "--etcdir", (dir.path() / "etc").string(), "--no-reload"},
                                 &out),
            0)
      << out;
  EXPECT_EQ(testing::read_text(dir.path() / "etc" / "controller.yaml"), "joint_gains: real\n");
  // a template is verified through an instance
  fs::copy_file(units / "quadnav-sim@.service", units / "quadnav-sim@41.service");
  const std::vector<std::string> verify{
      "/usr/bin/systemd-analyze", "verify", (units / "quadnav-perception.service").string(),
      (units / "quadnav-controller.service").string(), (units / "quadnav-sim@41.service").string()};
  ASSERT_EQ(testing::run_command(verify, &out), 0) << out;
  // systemd-analyze only warns about unknown keys: any output is a failure
  EXPECT_EQ(out, "") << out;
  // each unit reads what --etcdir installed, which must be there (a missing file had the
  // services start on loopback DDS, out of reach of the robot's other computer), waits for the
  // network, and does not retry a config error (exit 2)
  const std::string etc = (dir.path() / "etc").string();
  const std::map<std::string, std::string> config_of{{"quadnav-perception.service", "perception"},
                                                     {"quadnav-controller.service", "controller"},
                                                     {"quadnav-sim@.service", "sim"}};
  for (const auto& [unit, service] : config_of) {
    const std::string text = testing::read_text(units / unit);
    EXPECT_NE(text.find("Type=notify"), std::string::npos) << unit;
    EXPECT_NE(text.find("Restart=on-failure"), std::string::npos) << unit;
    EXPECT_NE(text.find("RestartPreventExitStatus=2"), std::string::npos) << unit;
    EXPECT_NE(text.find("WatchdogSec="), std::string::npos) << unit;
    EXPECT_NE(text.find("After=network-online.target"), std::string::npos) << unit;
    EXPECT_NE(text.find("EnvironmentFile=" + etc + "/quadnav.env\n"), std::string::npos) << unit;
    EXPECT_NE(text.find("--config " + etc + "/" + service + ".yaml"), std::string::npos) << unit;
    EXPECT_EQ(text.find(" /etc/quadnav/"), std::string::npos) << unit;
    EXPECT_EQ(text.find("=/etc/quadnav/"), std::string::npos) << unit;
    EXPECT_EQ(text.find("-/etc/quadnav/"), std::string::npos) << unit;
  }
  EXPECT_NE(testing::read_text(dir.path() / "etc" / "quadnav.env")
                .find("CYCLONEDDS_URI=file://" + etc + "/cyclonedds-lan.xml"),
            std::string::npos);
  // and a missing executable is refused before anything is installed
  EXPECT_EQ(testing::run_command(
                {std::string(QUADNAV_SOURCE_DIR) + "/deploy/systemd/install", "--bindir",
                 "/nonexistent", "--unitdir", (dir.path() / "u2").string(), "--no-reload"},
                &out),
            2);
  EXPECT_NE(out.find("/nonexistent/perception_service is missing"), std::string::npos) << out;
}

TEST(Systemd, AServiceNotifiesReadyAndFeedsTheWatchdog) {
  testing::TempDir dir;
  const fs::path sock_path = dir.path() / "notify.sock";
  const int sock = socket(AF_UNIX, SOCK_DGRAM | SOCK_CLOEXEC, 0);
  ASSERT_GE(sock, 0);
  sockaddr_un addr{};
  addr.sun_family = AF_UNIX;
  std::strncpy(addr.sun_path, sock_path.c_str(), sizeof(addr.sun_path) - 1);
  ASSERT_EQ(bind(sock, reinterpret_cast<const sockaddr*>(&addr), sizeof addr), 0);
  timeval tv{0, 200000};
  setsockopt(sock, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
  testing::ChildProcess service(
      {CONTROLLER_SERVICE_EXE, "--domain", std::to_string(testing::domains::kSystemdNotify),
       "--dds-config", "loopback"},
      {{"NOTIFY_SOCKET", sock_path.string()}, {"WATCHDOG_USEC", "1000000"}},
      (dir.path() / "controller.log").string());
  bool ready = false;
  int watchdogs = 0;
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(20);
  char buf[512];
  while ((!ready || watchdogs < 2) && std::chrono::steady_clock::now() < deadline) {
    const ssize_t n = recv(sock, buf, sizeof buf - 1, 0);
    if (n <= 0) continue;
    buf[n] = '\0';
    const std::string text(buf);
    ready |= text.find("READY=1") != std::string::npos;
    watchdogs += text.find("WATCHDOG=1") != std::string::npos ? 1 : 0;
  }
  close(sock);
  EXPECT_TRUE(ready) << "no READY=1 from controller_service";
  EXPECT_GE(watchdogs, 2) << "the watchdog was not fed";
}

// a main loop that stalls while the health thread runs: the watchdog is no longer fed, so
// systemd kills the process (WatchdogSec), and STATUS says why
TEST(Systemd, AStalledMainLoopStopsFeedingTheWatchdog) {
  testing::TempDir dir;
  const fs::path sock_path = dir.path() / "notify.sock";
  const int sock = socket(AF_UNIX, SOCK_DGRAM | SOCK_CLOEXEC, 0);
  ASSERT_GE(sock, 0);
  sockaddr_un addr{};
  addr.sun_family = AF_UNIX;
  std::strncpy(addr.sun_path, sock_path.c_str(), sizeof(addr.sun_path) - 1);
  ASSERT_EQ(bind(sock, reinterpret_cast<const sockaddr*>(&addr), sizeof addr), 0);
  timeval tv{0, 100000};
  setsockopt(sock, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
  const auto config = dir.path() / "stall.yaml";
  std::ofstream(config) << "stall_after_ms: 1000\nstall_timeout_ms: 500\nhealth_period_ms: 50\n";
  testing::ChildProcess service(
      {STALL_SERVICE_EXE, "--domain", std::to_string(testing::domains::kSystemdStall),
       "--dds-config", "loopback", "--config", config.string()},
      {{"NOTIFY_SOCKET", sock_path.string()}, {"WATCHDOG_USEC", "1000000"}},
      (dir.path() / "stall.log").string());
  bool ready = false;
  int watchdogs_before = 0;
  int watchdogs_after = 0;
  std::string status;
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(20);
  char buf[512];
  // from READY=1 until the failure is told, then a second more
  std::optional<std::chrono::steady_clock::time_point> told;
  while (std::chrono::steady_clock::now() < deadline &&
         (!told || std::chrono::steady_clock::now() < *told + std::chrono::seconds(1))) {
    const ssize_t n = recv(sock, buf, sizeof buf - 1, 0);
    if (n <= 0) continue;
    buf[n] = '\0';
    const std::string text(buf);
    ready |= text.find("READY=1") != std::string::npos;
    const bool fed = text.find("WATCHDOG=1") != std::string::npos;
    if (text.find("STATUS=failed") != std::string::npos && !told) {
      told = std::chrono::steady_clock::now();
      status = text;
    }
    (told ? watchdogs_after : watchdogs_before) += fed ? 1 : 0;
  }
  close(sock);
  EXPECT_TRUE(ready);
  EXPECT_GE(watchdogs_before, 5) << "the watchdog was not fed while the loop turned";
  ASSERT_TRUE(told) << "no STATUS=failed after the loop stalled";
  EXPECT_NE(status.find("main loop 'work' stalled"), std::string::npos) << status;
  EXPECT_EQ(watchdogs_after, 0) << "the watchdog was fed for a stalled loop";
}

}  // namespace
}  // namespace quadnav
