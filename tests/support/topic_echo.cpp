// topic_echo: a test peer that takes every contract type on test/in/<topic>, validates it like
// any quadnav reader, and writes it back unchanged on test/out/<topic>. It runs in the service
// frame, so its health reports how many samples it rejected.

#include <memory>
#include <vector>

#include "contract_types.hpp"
#include "quadnav/services/service_app.hpp"

namespace {

using namespace quadnav;
using namespace quadnav::services;

struct EchoBase {
  virtual ~EchoBase() = default;
  virtual void pump() = 0;
};

template <class T>
struct Echo final : EchoBase {
  Echo(ServiceContext& ctx, WaitSet& waitset)
      : in_topic(ctx.participant(), testing::echo_in_topic(TopicTraits<T>::kName)),
        out_topic(ctx.participant(), testing::echo_out_topic(TopicTraits<T>::kName)),
        reader(ctx.participant(), in_topic, &ctx.rejects()),
        writer(ctx.participant(), out_topic, ctx.stamp()),
        sample(std::make_unique<T>()) {
    waitset.attach(reader);
  }
  void pump() override {
    while (reader.take(*sample)) writer.write_raw(*sample);
  }
  Topic<T> in_topic;
  Topic<T> out_topic;
  Reader<T> reader;
  Writer<T> writer;
  std::unique_ptr<T> sample;
};

class EchoBody final : public ServiceBody {
 public:
  void configure(const Config& config) override { (void)config; }
  int run(ServiceContext& ctx) override {
    WaitSet waitset(ctx.participant());
    waitset.attach(ctx.shutdown_guard());
    std::vector<std::unique_ptr<EchoBase>> echoes;
    testing::for_each_contract_type([&](auto tag) {
      using T = typename decltype(tag)::type;
      echoes.push_back(std::make_unique<Echo<T>>(ctx, waitset));
    });
    ctx.health().set_state(quadnav_msg_HEALTH_READY, "echoing");
    while (!ctx.shutdown().requested()) {
      waitset.wait(std::chrono::milliseconds(100));
      for (auto& e : echoes) e->pump();
    }
    return kExitOk;
  }
};

}  // namespace

int main(int argc, char** argv) {
  EchoBody body;
  return run_service(argc, argv,
                     {"topic_echo", "topic_echo: echoes every contract type (test peer)."}, body);
}
