// The walking rig as the counterfactual foothold trainer uses it: observe a lift-off, walk one
// class on and try the others on forked copies. It runs in this process (the collector itself)
// or in a `foothold_rig` process that holds only the rig: quadnav has libtorch and its ~300
// libraries mapped, and forking it costs about twice as much as forking the small process.
#pragma once

#include <sys/types.h>

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "quadnav/perception/foothold_learning.hpp"

namespace quadnav::perception {

class FootholdRig {
 public:
  virtual ~FootholdRig() = default;
  /// FootholdCollector::observe(): the foothold image at this lift-off.
  virtual const std::vector<uint8_t>& observe() = 0;
  /// FootholdCollector::try_classes(classes, walk, walked).
  virtual std::vector<ClassOutcome> try_classes(const std::vector<double>& classes, size_t walk,
                                                FootholdStep& walked) = 0;
  virtual uint64_t scene_seed() const = 0;
  virtual uint64_t episode() const = 0;
  virtual uint64_t steps() const = 0;
  virtual uint64_t collisions() const = 0;
  virtual uint64_t lost_copies() const = 0;
  virtual const std::string& last_copy_failure() const = 0;
  /// Where it runs: "this process", or "foothold_rig (pid N)".
  virtual std::string where() const = 0;
};

/// The collector in this process.
std::unique_ptr<FootholdRig> local_foothold_rig(const FootholdTrainConfig& config,
                                                const sim::RobotModel& model, uint64_t seed);

/// A `foothold_rig` process started from `exe`, holding a FootholdCollector made of `config`,
/// the robot in `urdf` and `seed`: it walks the same lift-offs the local rig would, bit for bit.
/// Every call throws std::runtime_error naming the process when it dies (with its exit status
/// or signal), does not answer within `config.copy_timeout_s` + 60 s (it is killed then), or
/// reports an error; the process is stopped and reaped on destruction.
std::unique_ptr<FootholdRig> spawn_foothold_rig(const std::string& exe,
                                                const FootholdTrainConfig& config,
                                                const std::string& urdf, uint64_t seed);

/// The `foothold_rig` beside this process's executable, or "" when there is none.
std::string find_foothold_rig();

/// The helper's side (foothold_rig_main.cpp): reads the set-up and then requests from `in`,
/// answers on `out`, until told to stop or `in` closes. Returns the process's exit code.
int serve_foothold_rig(int in, int out);

}  // namespace quadnav::perception
