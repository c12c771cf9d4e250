#pragma once
// The split of scene seeds into development and test scenes.
//
// Benchmarks are judged on scenes the policy has never seen, as in the paper. The trainers draw
// from ranges of their own (`quadnav scenes split` prints them all); kTrainSeeds are the few
// scenes the tests and hand tuning use. Nothing (rewards, gains, thresholds, early stopping)
// may be tuned by looking at results on kTestSeeds; they are run for the reported numbers.

#include <array>
#include <cstdint>

namespace quadnav::sim {

/// Seeds for the tests and for decisions made by hand while developing.
inline constexpr std::array<uint64_t, 20> kTrainSeeds = {
    1000, 1001, 1002, 1003, 1004, 1005, 1006, 1007, 1008, 1009,
    1010, 1011, 1012, 1013, 1014, 1015, 1016, 1017, 1018, 1019,
};

/// Held-out seeds for the reported benchmarks only.
inline constexpr std::array<uint64_t, 5> kTestSeeds = {2000, 2001, 2002, 2003, 2004};

}  // namespace quadnav::sim
