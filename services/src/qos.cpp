#include "quadnav/services/qos.hpp"

namespace quadnav::services {

std::string_view to_string(QosProfile profile) {
  switch (profile) {
    case QosProfile::kSensor:
      return "sensor";
    case QosProfile::kCommand:
      return "command";
    case QosProfile::kState:
      return "state";
    case QosProfile::kEvent:
      return "event";
    case QosProfile::kStateStream:
      return "state-stream";
    case QosProfile::kSensorComplete:
      return "sensor-complete";
  }
  return "unknown";
}

QosPtr make_qos(QosProfile profile) {
  QosPtr qos(dds_create_qos());
  dds_qos_t* q = qos.get();
  switch (profile) {
    case QosProfile::kSensor:
    case QosProfile::kStateStream:
      dds_qset_reliability(q, DDS_RELIABILITY_BEST_EFFORT, 0);
      dds_qset_history(q, DDS_HISTORY_KEEP_LAST, 1);
      dds_qset_durability(q, DDS_DURABILITY_VOLATILE);
      break;
    case QosProfile::kCommand:
      dds_qset_reliability(q, DDS_RELIABILITY_RELIABLE, DDS_MSECS(100));
      dds_qset_history(q, DDS_HISTORY_KEEP_LAST, 1);
      dds_qset_durability(q, DDS_DURABILITY_VOLATILE);
      break;
    case QosProfile::kState:
      dds_qset_reliability(q, DDS_RELIABILITY_RELIABLE, DDS_MSECS(100));
      dds_qset_history(q, DDS_HISTORY_KEEP_LAST, 1);
      dds_qset_durability(q, DDS_DURABILITY_TRANSIENT_LOCAL);
      break;
    case QosProfile::kEvent:
      dds_qset_reliability(q, DDS_RELIABILITY_RELIABLE, DDS_MSECS(100));
      dds_qset_history(q, DDS_HISTORY_KEEP_ALL, 0);
      dds_qset_durability(q, DDS_DURABILITY_VOLATILE);
      break;
    case QosProfile::kSensorComplete:
      dds_qset_reliability(q, DDS_RELIABILITY_RELIABLE, DDS_MSECS(100));
      dds_qset_history(q, DDS_HISTORY_KEEP_LAST, 1);
      dds_qset_durability(q, DDS_DURABILITY_VOLATILE);
      break;
  }
  return qos;
}

QosPtr make_writer_qos(QosProfile profile) {
  switch (profile) {
    case QosProfile::kStateStream:
    case QosProfile::kSensorComplete: {
      QosPtr qos = make_qos(QosProfile::kSensorComplete);
      dds_qset_history(qos.get(), DDS_HISTORY_KEEP_LAST, kWriterRepairDepth);
      return qos;
    }
    case QosProfile::kCommand: {
      QosPtr qos = make_qos(profile);
      dds_qset_history(qos.get(), DDS_HISTORY_KEEP_LAST, kWriterRepairDepth);
      return qos;
    }
    case QosProfile::kSensor:
    case QosProfile::kState:
    case QosProfile::kEvent:
      break;
  }
  return make_qos(profile);
}

}  // namespace quadnav::services
