#pragma once
// The one QoS table: every reader and writer in quadnav takes its QoS from a profile here.

#include <dds/dds.h>

#include <memory>
#include <string_view>

namespace quadnav::services {

/// What a topic carries decides how it is delivered.
enum class QosProfile {
  kSensor,   ///< best effort, keep last 1: a newer frame replaces a lost one
  kCommand,  ///< reliable, keep last 1: only the latest command matters, but it must arrive
  kState,    ///< reliable, keep last 1 per instance, transient local: late joiners get the state
  kEvent,    ///< reliable, keep all: every event counts
  /// Small state samples at a fixed rate (the state estimate, ground truth): read like kSensor,
  /// but the writers are reliable, so a reader that must not miss one can ask kSensorComplete.
  kStateStream,
  /// Readers only: a kStateStream taken whole, for a reader whose result must not depend on a
  /// sample lost on the way (an orchestrator scoring a lockstep run, perception pairing a frame
  /// with the state of its moment). Reliable.
  kSensorComplete,
};

/// Samples a reliable writer keeps for repair: a sample lost on the way is sent again while
/// it is among the last this many (a command, a sensor reading).
inline constexpr int kWriterRepairDepth = 16;

std::string_view to_string(QosProfile profile);

struct QosDeleter {
  void operator()(dds_qos_t* qos) const { dds_delete_qos(qos); }
};
using QosPtr = std::unique_ptr<dds_qos_t, QosDeleter>;

/// A fresh QoS object for a reader of `profile`.
QosPtr make_qos(QosProfile profile);

/// A fresh QoS object for a writer of `profile`: as the reader's, except that kStateStream
/// writers are reliable (a best-effort reader takes what comes, a kSensorComplete one has
/// losses sent again) and they and command writers keep kWriterRepairDepth samples for that
/// repair. Camera frames (kSensor) stay best effort: repairing 64 kB frames would slow a
/// realtime stream for readers that only want the newest.
QosPtr make_writer_qos(QosProfile profile);

}  // namespace quadnav::services
