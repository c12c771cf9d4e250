// Two process pairs on different DDS domains, running at once, never see each other.

#include <gtest/gtest.h>

#include <atomic>
#include <set>
#include <thread>

#include "contract_types.hpp"
#include "quadnav/services/dds.hpp"
#include "quadnav/services/logging.hpp"
#include "test_support.hpp"

namespace quadnav {
namespace {

using namespace services;
using testing::wait_until;

struct DomainRun {
  uint32_t domain;
  std::string tag;
  int echoed = 0;
  std::set<std::string> foreign_sources;  // anything not ours that arrived
  std::set<std::string> health_names;
};

void exercise(DomainRun& run) {
  Logger log = make_logger("isolation-" + run.tag, spdlog::level::warn);
  RejectLog rejects(log);
  testing::ChildProcess echo({TOPIC_ECHO_EXE, "--domain", std::to_string(run.domain), "--name",
                              "echo-" + run.tag, "--dds-config", "loopback", "--log-level",
                              "warn"});
  Participant p(run.domain, testing::loopback_config());
  Topic<msg::ComCommand> in(p, testing::echo_in_topic(TopicTraits<msg::ComCommand>::kName));
  Topic<msg::ComCommand> out(p, testing::echo_out_topic(TopicTraits<msg::ComCommand>::kName));
  Topic<msg::Health> health(p);
  Writer<msg::ComCommand> writer(p, in, HeaderStamp{"src-" + run.tag, nullptr});
  Reader<msg::ComCommand> reader(p, out, &rejects);
  Reader<msg::Health> health_reader(p, health, &rejects);
  if (!wait_until([&] { return writer.matched() >= 1 && reader.matched() >= 1; },
                  std::chrono::seconds(10))) {
    return;
  }
  // Our endpoints matching says nothing of the echo's: its writer can discover our reader after
  // it echoed the first sample, which is then lost (volatile). So the first echo to come back
  // (of a warm-up sample, not counted) opens the run.
  msg::ComCommand c{};
  c.v_forward_mps = -1.0;
  const bool warm = wait_until(
      [&] {
        writer.publish(c);
        std::this_thread::sleep_for(std::chrono::milliseconds(20));
        msg::ComCommand got{};
        bool any = false;
        while (reader.take(got)) {
          const std::string src(field_view(got.header.source));
          if (src != "src-" + run.tag) run.foreign_sources.insert(src);
          any = true;
        }
        return any;
      },
      std::chrono::seconds(10));
  if (!warm) return;
  std::this_thread::sleep_for(std::chrono::milliseconds(50));  // the warm-up's last echoes
  {
    msg::ComCommand got{};
    while (reader.take(got)) {
      const std::string src(field_view(got.header.source));
      if (src != "src-" + run.tag) run.foreign_sources.insert(src);
    }
  }
  for (int i = 0; i < 50; ++i) {
    c.v_forward_mps = 0.001 * i;
    writer.publish(c);
    msg::ComCommand got{};
    wait_until(
        [&] {
          bool any = false;
          while (reader.take(got)) {
            any = true;
            const std::string src(field_view(got.header.source));
            if (src != "src-" + run.tag)
              run.foreign_sources.insert(src);
            else if (got.v_forward_mps >= 0.0)  // not a late warm-up echo
              ++run.echoed;
          }
          return any;
        },
        std::chrono::seconds(2));
  }
  msg::Health h{};
  wait_until(
      [&] {
        while (health_reader.take(h)) run.health_names.insert(std::string(field_view(h.name)));
        return !run.health_names.empty();
      },
      std::chrono::seconds(5));
  // keep listening a little longer for anything from the other domain
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  while (health_reader.take(h)) run.health_names.insert(std::string(field_view(h.name)));
}

TEST(DomainIsolation, ConcurrentRunsOnTwoDomainsDoNotSeeEachOther) {
  DomainRun a{testing::domains::kIsolationA, "a", 0, {}, {}};
  DomainRun b{testing::domains::kIsolationB, "b", 0, {}, {}};
  std::thread ta([&] { exercise(a); });
  std::thread tb([&] { exercise(b); });
  ta.join();
  tb.join();
  for (const DomainRun* run : {&a, &b}) {
    EXPECT_EQ(run->echoed, 50) << "domain " << run->domain;
    EXPECT_TRUE(run->foreign_sources.empty()) << "domain " << run->domain << " saw another domain";
    EXPECT_EQ(run->health_names, (std::set<std::string>{"echo-" + run->tag}))
        << "domain " << run->domain;
  }
}

}  // namespace
}  // namespace quadnav
