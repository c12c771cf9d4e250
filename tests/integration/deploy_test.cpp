// The robot's deployment: the systemd units install and pass `systemd-analyze verify` with no
// warning (unknown keys, missing executables), and a service started as systemd would start it
// tells systemd it is ready and feeds the watchdog.

#include <gtest/gtest.h>

#include <sys/socket.h>
#include <sys/un.h>
#include <unistd.h>

#include <chrono>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <optional>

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

// what a robot computer needs written for it: absolute paths however the folders were given
// (systemd refuses a relative ExecStart), the interface facing the robot's LAN (Cyclone fails
// on an eth0 the host does not have), and units that keep retrying while the network comes up
TEST(Systemd, RelativeFoldersAndTheInterfaceAreWrittenAsTheUnitsNeedThem) {
  testing::TempDir dir;
  const fs::path bindir = fs::path(SIM_SERVICE_EXE).parent_path();
  const fs::path relative_bin = fs::relative(bindir, dir.path());
  std::string out;
  ASSERT_EQ(testing::run_command(
                {"/bin/sh", "-c",
                 "cd '" + dir.path().string() + "' && '" + std::string(QUADNAV_SOURCE_DIR) +
                     "/deploy/systemd/install' --bindir '" + relative_bin.string() +
                     "' --unitdir units --etcdir etc --no-reload --interface lo"},
                &out),
            0)
      << out;
  const std::string unit = testing::read_text(dir.path() / "units" / "quadnav-controller.service");
  EXPECT_NE(unit.find("ExecStart=" + fs::weakly_canonical(bindir).string()), std::string::npos)
      << unit;
  EXPECT_NE(unit.find("--config " + dir.path().string() + "/etc/controller.yaml"),
            std::string::npos)
      << unit;
  EXPECT_NE(unit.find("StartLimitIntervalSec=0"), std::string::npos) << unit;
  const fs::path env = dir.path() / "etc" / "quadnav.env";
  EXPECT_NE(testing::read_text(env).find("\nQUADNAV_DDS_INTERFACE=lo\n"), std::string::npos)
      << testing::read_text(env);
  // a rerun keeps quadnav.env but sets the interface it is given, once
  ASSERT_EQ(testing::run_command(
                {std::string(QUADNAV_SOURCE_DIR) + "/deploy/systemd/install", "--bindir",
                 bindir.string(), "--unitdir", (dir.path() / "units").string(), "--etcdir",
                 (dir.path() / "etc").string(), "--no-reload", "--interface", "eth7"},
                &out),
            0)
      << out;
  EXPECT_NE(out.find("no network interface 'eth7'"), std::string::npos) << out;
  const std::string text = testing::read_text(env);
  EXPECT_NE(text.find("\nQUADNAV_DDS_INTERFACE=eth7\n"), std::string::npos) << text;
  EXPECT_EQ(text.find("QUADNAV_DDS_INTERFACE=lo"), std::string::npos) << text;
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

// health_period_ms may be up to 10 s, the units' WatchdogSec is 2-10 s: the watchdog is fed
// at a quarter of its period between two health samples (before, only with each sample, and
// systemd killed a controller whose samples were 5 s apart 2 s after it started)
TEST(Systemd, TheWatchdogIsFedInItsPeriodWhateverTheHealthPeriod) {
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
  const auto config = dir.path() / "controller.yaml";
  std::ofstream(config) << "health_period_ms: 5000\n";
  testing::ChildProcess service(
      {CONTROLLER_SERVICE_EXE, "--domain", std::to_string(testing::domains::kSystemdSlowHealth),
       "--dds-config", "loopback", "--config", config.string()},
      {{"NOTIFY_SOCKET", sock_path.string()}, {"WATCHDOG_USEC", "1000000"}},
      (dir.path() / "controller.log").string());
  std::optional<std::chrono::steady_clock::time_point> ready;
  int watchdogs = 0;
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(20);
  char buf[512];
  // the 3 s after READY=1: no health sample falls due in them, and a 1 s watchdog expires
  // three times over
  while (std::chrono::steady_clock::now() < deadline &&
         (!ready || std::chrono::steady_clock::now() < *ready + std::chrono::seconds(3))) {
    const ssize_t n = recv(sock, buf, sizeof buf - 1, 0);
    if (n <= 0) continue;
    buf[n] = '\0';
    const std::string text(buf);
    if (!ready && text.find("READY=1") != std::string::npos)
      ready = std::chrono::steady_clock::now();
    if (ready) watchdogs += text.find("WATCHDOG=1") != std::string::npos ? 1 : 0;
  }
  close(sock);
  ASSERT_TRUE(ready) << "no READY=1 from controller_service";
  // 12 feeds at 250 ms; 4 leave room for a loaded machine and still beat every second
  EXPECT_GE(watchdogs, 4) << "the watchdog was not fed between the health samples";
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

// a stall seen between two health samples 5 s apart is told at once (Health and systemd's
// STATUS), not at the next sample, by which time the watchdog (1 s here) would have killed
// the process without a word
TEST(Systemd, AStallBetweenSlowHealthSamplesIsToldAtOnce) {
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
  std::ofstream(config) << "stall_after_ms: 500\nstall_timeout_ms: 500\nhealth_period_ms: 5000\n";
  testing::ChildProcess service(
      {STALL_SERVICE_EXE, "--domain", std::to_string(testing::domains::kSystemdSlowHealthStall),
       "--dds-config", "loopback", "--config", config.string()},
      {{"NOTIFY_SOCKET", sock_path.string()}, {"WATCHDOG_USEC", "1000000"}},
      (dir.path() / "stall.log").string());
  std::optional<std::chrono::steady_clock::time_point> ready;
  std::optional<std::chrono::steady_clock::time_point> told;
  std::string status;
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(20);
  char buf[512];
  while (!told && std::chrono::steady_clock::now() < deadline) {
    const ssize_t n = recv(sock, buf, sizeof buf - 1, 0);
    if (n <= 0) continue;
    buf[n] = '\0';
    const std::string text(buf);
    if (!ready && text.find("READY=1") != std::string::npos)
      ready = std::chrono::steady_clock::now();
    if (text.find("STATUS=failed") != std::string::npos) {
      told = std::chrono::steady_clock::now();
      status = text;
    }
  }
  close(sock);
  ASSERT_TRUE(ready);
  ASSERT_TRUE(told) << "no STATUS=failed after the loop stalled";
  EXPECT_NE(status.find("main loop 'work' stalled"), std::string::npos) << status;
  // the stall starts 0.5 s after READY and counts after 0.5 s more; the next sample is 5 s off
  EXPECT_LT(*told - *ready, std::chrono::milliseconds(3000));
}

}  // namespace
}  // namespace quadnav
