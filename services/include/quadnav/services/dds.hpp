#pragma once
// RAII C++ over the Cyclone DDS C API: participant, topic, typed writer and reader, waitset.
//
// Every entity is owned by exactly one object and deleted with it. Errors from Cyclone become
// DdsError exceptions at construction; hot-path calls (write, take, wait) return values.

#include <dds/dds.h>

#include <chrono>
#include <cstdint>
#include <cstring>
#include <functional>
#include <memory>
#include <stdexcept>
#include <string>
#include <string_view>

#include "quadnav/services/clock.hpp"
#include "quadnav/services/messages.hpp"
#include "quadnav/services/qos.hpp"
#include "quadnav/services/validate.hpp"

namespace quadnav::services {

/// A Cyclone call that failed: what was attempted, and Cyclone's return code.
class DdsError : public std::runtime_error {
 public:
  DdsError(const std::string& what, dds_return_t code);
  dds_return_t code() const { return code_; }

 private:
  dds_return_t code_;
};

/// Owns one dds_entity_t and deletes it on destruction. Move-only.
class Entity {
 public:
  Entity() = default;
  explicit Entity(dds_entity_t handle) : handle_(handle) {}
  ~Entity() { reset(); }
  Entity(const Entity&) = delete;
  Entity& operator=(const Entity&) = delete;
  Entity(Entity&& other) noexcept : handle_(other.handle_) { other.handle_ = 0; }
  Entity& operator=(Entity&& other) noexcept;

  dds_entity_t handle() const { return handle_; }
  void reset();

 private:
  dds_entity_t handle_ = 0;
};

/// A DDS domain participant. The first participant of a domain in a process sets the domain's
/// Cyclone configuration; later ones on the same domain share it.
class Participant final {
 public:
  /// `config_xml` is Cyclone XML (see dds_config.hpp); empty means Cyclone's own default.
  Participant(uint32_t domain_id, const std::string& config_xml);
  ~Participant();
  Participant(const Participant&) = delete;
  Participant& operator=(const Participant&) = delete;

  dds_entity_t handle() const { return participant_.handle(); }
  uint32_t domain_id() const { return domain_id_; }

 private:
  uint32_t domain_id_;
  std::shared_ptr<Entity> domain_;
  Entity participant_;
};

/// A topic of contract type T; the name defaults to the contract's.
template <class T>
class Topic final {
 public:
  explicit Topic(const Participant& participant, std::string name = TopicTraits<T>::kName)
      : name_(std::move(name)) {
    const dds_entity_t t = dds_create_topic(participant.handle(), TopicTraits<T>::descriptor(),
                                            name_.c_str(), nullptr, nullptr);
    if (t < 0) throw DdsError("cannot create topic '" + name_ + "'", t);
    topic_ = Entity(t);
  }
  dds_entity_t handle() const { return topic_.handle(); }
  const std::string& name() const { return name_; }

 private:
  std::string name_;
  Entity topic_;
};

/// Who writes, and on which clock: what a writer puts in every header.
struct HeaderStamp {
  std::string source;
  const Clock* clock = nullptr;
};

/// Fills `header` for a sample about to be written.
void stamp_header(msg::Header& header, const HeaderStamp& stamp, uint64_t seq);

/// Safe view of a fixed-size, possibly unterminated char field.
template <size_t N>
std::string_view field_view(const char (&text)[N]) {
  return std::string_view(text, strnlen(text, N));
}

/// Copies `text` into a fixed-size char field, truncating, always NUL-terminated.
template <size_t N>
void set_field(char (&field)[N], std::string_view text) {
  const size_t n = std::min(text.size(), N - 1);
  std::memcpy(field, text.data(), n);
  std::memset(field + n, 0, N - n);
}

/// Writes samples of T; publish() stamps the header first.
template <class T>
class Writer final {
 public:
  Writer(const Participant& participant, const Topic<T>& topic, HeaderStamp stamp,
         QosProfile profile = TopicTraits<T>::kQos)
      : stamp_(std::move(stamp)), topic_name_(topic.name()) {
    QosPtr qos = make_writer_qos(profile);
    const dds_entity_t w =
        dds_create_writer(participant.handle(), topic.handle(), qos.get(), nullptr);
    if (w < 0) throw DdsError("cannot create writer on '" + topic.name() + "'", w);
    writer_ = Entity(w);
  }

  /// Stamps the header (version, source, sequence, time) and writes. False on failure.
  bool publish(T& sample) {
    stamp_header(sample.header, stamp_, ++seq_);
    return dds_write(writer_.handle(), &sample) >= 0;
  }
  /// Stamps the header as publish() would, for a sample written later with write_raw.
  void stamp(T& sample) { stamp_header(sample.header, stamp_, ++seq_); }
  /// Writes exactly what it is given: for samples stamped before, relays and tests of bad input.
  bool write_raw(const T& sample) { return dds_write(writer_.handle(), &sample) >= 0; }

  /// Number of readers currently matched.
  int matched() const {
    dds_publication_matched_status_t status{};
    if (dds_get_publication_matched_status(writer_.handle(), &status) < 0) return 0;
    return static_cast<int>(status.current_count);
  }
  dds_entity_t handle() const { return writer_.handle(); }
  const std::string& topic_name() const { return topic_name_; }
  uint64_t sequence() const { return seq_; }

 private:
  HeaderStamp stamp_;
  std::string topic_name_;
  Entity writer_;
  uint64_t seq_ = 0;
};

/// Reads samples of T. take() hands out only samples that pass validate(); the others are
/// dropped, counted and logged through the RejectLog.
template <class T>
class Reader final {
 public:
  /// `keep_last` > 0 keeps that many samples for take() instead of the profile's history.
  Reader(const Participant& participant, const Topic<T>& topic, RejectLog* rejects,
         QosProfile profile = TopicTraits<T>::kQos, int keep_last = 0)
      : topic_name_(topic.name()), rejects_(rejects), scratch_(std::make_unique<T>()) {
    QosPtr qos = make_qos(profile);
    if (keep_last > 0) dds_qset_history(qos.get(), DDS_HISTORY_KEEP_LAST, keep_last);
    const dds_entity_t r =
        dds_create_reader(participant.handle(), topic.handle(), qos.get(), nullptr);
    if (r < 0) throw DdsError("cannot create reader on '" + topic.name() + "'", r);
    reader_ = Entity(r);
  }

  /// Moves the oldest valid sample into `out`; false when none is left. `out` is untouched
  /// unless it returns true.
  bool take(T& out, dds_sample_info_t* info_out = nullptr) {
    for (;;) {
      dds_sample_info_t info{};
      std::memset(scratch_.get(), 0, sizeof(T));
      void* buffers[1] = {scratch_.get()};
      const dds_return_t n = dds_take(reader_.handle(), buffers, &info, 1, 1);
      if (n <= 0) return false;
      if (!info.valid_data) continue;
      if (Rejection why = validate(*scratch_)) {
        ++rejected_;
        if (rejects_ != nullptr) {
          rejects_->reject(topic_name_, field_view(scratch_->header.source), *why);
        }
        if (on_rejected_) on_rejected_(*scratch_);
        continue;
      }
      std::memcpy(&out, scratch_.get(), sizeof(T));
      if (info_out != nullptr) *info_out = info;
      return true;
    }
  }

  /// Called by take(), on its thread, with each sample it refuses (after the RejectLog has it):
  /// for a reader whose peer waits for an answer to every sample, as a lockstep sim waits for
  /// each camera frame's. The sample failed validate(): read only what the answer needs.
  void on_rejected(std::function<void(const T&)> hook) { on_rejected_ = std::move(hook); }

  /// Takes everything waiting and keeps the newest valid sample; false when none was valid.
  bool take_latest(T& out) {
    bool any = false;
    while (take(out)) any = true;
    return any;
  }

  /// Calls `on_data` on the DDS receive thread each time samples arrive (a listener), instead
  /// of a thread woken through a waitset: one thread hand-off less per sample. It must not
  /// block: that thread delivers every other sample of this participant too. Null removes it,
  /// waiting for a call in progress to end.
  void on_data(std::function<void()> on_data) {
    if (!on_data) {
      dds_set_listener(reader_.handle(), nullptr);  // waits for a callback in progress
      on_data_.reset();
      return;
    }
    auto f = std::make_unique<std::function<void()>>(std::move(on_data));
    dds_listener_t* listener = dds_create_listener(f.get());
    dds_lset_data_available(
        listener, [](dds_entity_t, void* arg) { (*static_cast<std::function<void()>*>(arg))(); });
    const dds_return_t rc = dds_set_listener(reader_.handle(), listener);
    dds_delete_listener(listener);
    if (rc < 0) throw DdsError("cannot listen on '" + topic_name_ + "'", rc);
    on_data_ = std::move(f);  // the one replaced is no longer called: set_listener returned
  }

  int matched() const {
    dds_subscription_matched_status_t status{};
    if (dds_get_subscription_matched_status(reader_.handle(), &status) < 0) return 0;
    return static_cast<int>(status.current_count);
  }
  dds_entity_t handle() const { return reader_.handle(); }
  const std::string& topic_name() const { return topic_name_; }
  uint64_t rejected() const { return rejected_; }

 private:
  std::string topic_name_;
  RejectLog* rejects_;
  std::unique_ptr<T> scratch_;
  std::unique_ptr<std::function<void()>> on_data_;  // outlives reader_, whose listener calls it
  Entity reader_;
  uint64_t rejected_ = 0;
  std::function<void(const T&)> on_rejected_;
};

/// A condition a thread sets to wake a waitset: shutdown, a timer, a peer's request.
class GuardCondition final {
 public:
  explicit GuardCondition(const Participant& participant);
  void trigger();
  void clear();
  bool triggered() const;
  dds_entity_t handle() const { return guard_.handle(); }

 private:
  Entity guard_;
};

/// Blocks until data arrives on an attached reader, a guard condition fires, or a timeout.
class WaitSet final {
 public:
  explicit WaitSet(const Participant& participant);

  /// Wakes when `reader` holds samples not yet taken.
  template <class T>
  void attach(const Reader<T>& reader) {
    attach_reader_handle(reader.handle());
  }
  void attach(const GuardCondition& guard);

  /// Number of attached conditions that fired; 0 on timeout.
  int wait(std::chrono::nanoseconds timeout);

 private:
  void attach_reader_handle(dds_entity_t reader);

  Entity waitset_;
  std::vector<Entity> conditions_;
};

}  // namespace quadnav::services
