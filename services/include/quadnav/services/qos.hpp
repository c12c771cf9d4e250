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
};

std::string_view to_string(QosProfile profile);

struct QosDeleter {
  void operator()(dds_qos_t* qos) const { dds_delete_qos(qos); }
};
using QosPtr = std::unique_ptr<dds_qos_t, QosDeleter>;

/// A fresh QoS object for `profile`, for both readers and writers.
QosPtr make_qos(QosProfile profile);

}  // namespace quadnav::services
