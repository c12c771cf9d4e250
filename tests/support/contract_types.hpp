#pragma once
// Every contract type, as a type list for tests that cover them all.

#include <string>
#include <type_traits>

#include "quadnav/services/messages.hpp"

namespace quadnav::testing {

template <class... Ts>
struct TypeList {};

using ContractTypes =
    TypeList<msg::Clock, msg::DepthFrame, msg::GrayFrame, msg::Imu, msg::JointState,
             msg::StateEstimate, msg::GroundTruth, msg::ComCommand, msg::FootholdOffset,
             msg::NavGoal, msg::JointCommand, msg::EpisodeControl, msg::EpisodeStatus,
             msg::EpisodeEvent, msg::Health>;

/// Calls f(std::type_identity<T>{}) for every contract type T.
template <class F, class... Ts>
void for_each_type(TypeList<Ts...>, F&& f) {
  (f(std::type_identity<Ts>{}), ...);
}
template <class F>
void for_each_contract_type(F&& f) {
  for_each_type(ContractTypes{}, std::forward<F>(f));
}

inline std::string echo_in_topic(const char* name) { return std::string("test/in/") + name; }
inline std::string echo_out_topic(const char* name) { return std::string("test/out/") + name; }

}  // namespace quadnav::testing
