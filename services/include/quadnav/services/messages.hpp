#pragma once
// The generated contract types under short C++ names, with each topic's name and QoS profile.

#include <quadnav.h>

#include <cstdint>

#include "quadnav/services/qos.hpp"

namespace quadnav::msg {

using Header = quadnav_msg_Header;
using Clock = quadnav_msg_Clock;
using DepthFrame = quadnav_msg_DepthFrame;
using GrayFrame = quadnav_msg_GrayFrame;
using Imu = quadnav_msg_Imu;
using JointState = quadnav_msg_JointState;
using StateEstimate = quadnav_msg_StateEstimate;
using GroundTruth = quadnav_msg_GroundTruth;
using ComCommand = quadnav_msg_ComCommand;
using FootholdOffset = quadnav_msg_FootholdOffset;
using NavGoal = quadnav_msg_NavGoal;
using JointCommand = quadnav_msg_JointCommand;
using EpisodeControl = quadnav_msg_EpisodeControl;
using EpisodeStatus = quadnav_msg_EpisodeStatus;
using EpisodeEvent = quadnav_msg_EpisodeEvent;
using Health = quadnav_msg_Health;
using ClockKind = quadnav_msg_ClockKind;

inline constexpr unsigned kContractVersion = quadnav_msg_CONTRACT_VERSION;
inline constexpr int kNumJoints = quadnav_msg_NUM_JOINTS;
inline constexpr int kNumLegs = quadnav_msg_NUM_LEGS;
inline constexpr int kDepthMaxPixels = quadnav_msg_DEPTH_MAX_PIXELS;
inline constexpr int kGrayMaxPixels = quadnav_msg_GRAY_MAX_PIXELS;

/// On sim time, perception pairs a camera frame with the newest state/estimate stamped at least
/// this long (two 2 ms ticks) before the frame; the controller sends that one when the joint
/// state says a frame is taken (JointState frame_taken, StateEstimate complete_to_ns).
inline constexpr int64_t kFrameStateLagNs = 4'000'000;

}  // namespace quadnav::msg

namespace quadnav::services {

/// Binds a contract type to its generated descriptor, its default topic name and its QoS.
template <class T>
struct TopicTraits;

#define QUADNAV_TOPIC(TYPE, NAME, PROFILE)                                                   \
  template <>                                                                                \
  struct TopicTraits<msg::TYPE> {                                                            \
    static constexpr const char* kName = NAME;                                               \
    static constexpr const char* kTypeName = #TYPE;                                          \
    static constexpr QosProfile kQos = PROFILE;                                              \
    static const dds_topic_descriptor_t* descriptor() { return &quadnav_msg_##TYPE##_desc; } \
  }

QUADNAV_TOPIC(Clock, "sim/clock", QosProfile::kCommand);
QUADNAV_TOPIC(DepthFrame, "sensor/front_depth", QosProfile::kSensor);
QUADNAV_TOPIC(GrayFrame, "sensor/foothold_gray", QosProfile::kSensor);
QUADNAV_TOPIC(Imu, "sensor/imu", QosProfile::kSensor);
// reliable: in lockstep a lost joint state would stall the tick until the timeout
QUADNAV_TOPIC(JointState, "sensor/joint_state", QosProfile::kCommand);
QUADNAV_TOPIC(StateEstimate, "state/estimate", QosProfile::kStateStream);
QUADNAV_TOPIC(GroundTruth, "state/ground_truth", QosProfile::kStateStream);
QUADNAV_TOPIC(ComCommand, "cmd/com_velocity", QosProfile::kCommand);
QUADNAV_TOPIC(FootholdOffset, "cmd/foothold_offset", QosProfile::kCommand);
QUADNAV_TOPIC(JointCommand, "cmd/joint", QosProfile::kCommand);
QUADNAV_TOPIC(NavGoal, "task/goal", QosProfile::kState);
QUADNAV_TOPIC(EpisodeControl, "episode/control", QosProfile::kEvent);
QUADNAV_TOPIC(EpisodeStatus, "episode/status", QosProfile::kState);
QUADNAV_TOPIC(EpisodeEvent, "episode/event", QosProfile::kEvent);
QUADNAV_TOPIC(Health, "health", QosProfile::kState);

#undef QUADNAV_TOPIC

}  // namespace quadnav::services
