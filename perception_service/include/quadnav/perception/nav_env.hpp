#pragma once
// The navigation policy's world in training: the abstract robot box of SimWorld in a generated
// scene, the observation the policy sees, the rewards of eq. 1-3 and the privileged planner
// whose actions the policy is first cloned from. Free of libtorch and DDS.

#include <Eigen/Core>

#include <cstdint>
#include <limits>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "quadnav/sim/occupancy.hpp"
#include "quadnav/sim/scene.hpp"
#include "quadnav/sim/sim_world.hpp"

namespace quadnav::perception {

// The paper's action ranges (section 3.1).
inline constexpr double kMaxNavSpeedMps = 0.3;
inline constexpr double kMaxNavYawRateRadS = 0.5235987755982988;  // pi / 6
/// Success: within twice the agent's width of the goal (section 5.1.3).
inline constexpr double kSuccessRadiusM = 2 * 0.4875;
/// Depth the observation is scaled by: the front camera's far clip.
inline constexpr double kDepthFarM = 5.0;
/// Goal distances are divided by this in the task observation.
inline constexpr double kGoalScaleM = 5.0;
/// Task observation length: the paper's 3, the values NavMemory adds, and those its map adds.
inline constexpr int kNavTaskDims = 3;
inline constexpr int kNavMemoryDims = 10;
inline constexpr int kNavMapDims = 32;
inline constexpr int kNavPlanDims = 17;

/// What a navigation policy remembers between decisions: nothing (the paper's reactive net),
/// its commands and past poses (NavMemory), those and a map of what its camera saw (NavMemory
/// with NavLocalMap), or all that and the way to the goal over that map
/// (NavLocalMap::write_plan).
enum class NavMemoryKind { kNone, kPoses, kMap, kPlan };
inline constexpr bool nav_memory_draws_map(NavMemoryKind memory) {
  return memory == NavMemoryKind::kMap || memory == NavMemoryKind::kPlan;
}
inline constexpr int nav_task_dims(NavMemoryKind memory) {
  return kNavTaskDims + (memory == NavMemoryKind::kNone ? 0 : kNavMemoryDims) +
         (nav_memory_draws_map(memory) ? kNavMapDims : 0) +
         (memory == NavMemoryKind::kPlan ? kNavPlanDims : 0);
}
inline constexpr int kNavMaxTaskDims = nav_task_dims(NavMemoryKind::kPlan);
/// The memory a checkpoint with `task_dims` task inputs was trained with; nullopt for a count
/// this build does not know.
std::optional<NavMemoryKind> nav_memory_for_task_dims(int task_dims);
/// The task input counts this build knows and what each means, for error messages: "3 (the
/// paper's), 13 (memory), ...".
std::string known_nav_task_dims();
/// "off", "on" (poses), "map" or "plan", as `quadnav train nav --memory` takes them.
const char* to_string(NavMemoryKind memory);
std::optional<NavMemoryKind> parse_nav_memory(const std::string& text);

/// The discrete actions: every pair of a forward speed and a yaw rate.
class NavActionGrid final {
 public:
  /// The default: v in {-0.15, 0, 0.1, 0.2, 0.3} m/s x yaw rate in 5 steps over [-pi/6, pi/6].
  NavActionGrid();
  NavActionGrid(std::vector<double> v_mps, std::vector<double> yaw_rad_s);
  /// From a checkpoint's label_positions (v, yaw rate per class).
  static NavActionGrid from_labels(const std::vector<double>& labels);

  int size() const { return static_cast<int>(v_.size() * yaw_.size()); }
  double v_mps(int action) const { return v_[static_cast<size_t>(action) / yaw_.size()]; }
  double yaw_rad_s(int action) const { return yaw_[static_cast<size_t>(action) % yaw_.size()]; }
  /// The action closest to (v, yaw rate), each axis scaled by its range.
  int nearest(double v_mps, double yaw_rad_s) const;
  std::vector<double> labels() const;  ///< (v, yaw) per action, for CheckpointMeta

 private:
  std::vector<double> v_;
  std::vector<double> yaw_;
};

/// Rewards of eq. 1-3 and the episode limits.
struct NavRewardConfig {
  double potential_weight = -5.0;  ///< omega_0 (< 0): per metre of geodesic distance gained
  double collision_weight = -0.1;  ///< omega_1: per obstacle touched in a step
  double success_reward = 10.0;
  double blocked_penalty = 0.0;  ///< extra, when the box could not move as commanded
  /// at an end the benchmark counts as a crash (a fall, or the walking robot held still 15 s
  /// against something); only the concrete robot's episodes end so. 0: none, as in eq. 1-3
  double crash_reward = 0.0;
};

/// What the planner that teaches the navigation policy knows of the scene. kGlobal: the scene's
/// exact occupancy grid (privileged; the paper's "pretrained" start). kSeen: only the map the
/// front camera has drawn this episode (NavLocalMap), unseen cells free, so its choices follow
/// from what the policy itself has observed and a student can learn to make them.
enum class NavTeacher { kGlobal, kSeen };
const char* to_string(NavTeacher teacher);
/// "global" | "seen"; nothing for anything else.
std::optional<NavTeacher> parse_nav_teacher(const std::string& text);

struct NavEnvConfig {
  int depth_size = 128;  ///< the net's input; the 128 x 128 frame is averaged down to it
  double action_period_s = 1.0 / 13.0;  ///< the paper's 13 Hz policy
  int substeps = 4;     ///< SimWorld steps per action (its step_s = period / substeps)
  int max_steps = 600;  ///< per episode: 46 s at 13 Hz
  NavRewardConfig reward;
  double dynamic_share = 0.3;        ///< of the generated scenes, with moving objects and people
  double moving_target_share = 0.0;  ///< of the dynamic ones, with a moving goal
  double depth_noise = 0.0;          ///< the front camera's noise (a fraction of depth)
  /// Added to each side of the paper's 0.485 x 0.275 m collision box (front, back, left, right):
  /// the concrete robot's legs swing past the box, and it follows its commands less exactly.
  double box_margin_m = 0.0;
  /// The planner sweeps the box along each action before it commits to one (see expert()).
  bool expert_lookahead = true;
  /// What the planner that labels DAgger's data (and the imitation term) knows.
  NavTeacher teacher = NavTeacher::kGlobal;
  /// What the task observation remembers (see nav_task_dims).
  NavMemoryKind memory = NavMemoryKind::kNone;
  int task_dims() const { return nav_task_dims(memory); }
};

/// Task observation: the goal in the robot frame and the forward speed, scaled to about [-1, 1].
std::array<float, kNavTaskDims> task_observation(const Eigen::Vector2d& goal_body_m,
                                                 double v_forward_mps);

/// The forward speed a navigation policy is given in training (NavEnv, DdsNavEnv): the robot's
/// displacement between two decisions along its mean heading over them, over the time between
/// them (poses x, y in m, yaw in rad; s). Backing up, it is negative. On the abstract box, which
/// moves along its heading, it is the box's speed, as the state estimate's velocity along the
/// heading that perception_service gives is (docs/perception.md, "The speed input"). Throws
/// std::invalid_argument when `dt_s` is not positive.
double nav_speed_input(const Eigen::Vector3d& before, const Eigen::Vector3d& after, double dt_s);

/// A map of what the front camera has seen this episode, read out as a scan around the robot.
///
/// Each frame marks a world grid (0.1 m cells, 20 m square around the episode's first pose):
/// every fourth column of the depth image is a bearing; its nearest pixel between 0.07 m (what
/// the box steps over, kSteppableHeightM) and 0.40 m (above the box) above the floor is an
/// obstacle, and the cells from the camera to it (or to 3 m when there is none) are free. The
/// robot's own footprint is free too. Evidence adds up per cell, so a person who walks away is
/// cleared by the frames that see through where it stood. The readout, in the robot's current
/// body frame, has 16 sectors of 22.5 degrees (sector 0 straight ahead, counting to the left),
/// each with two values over three rays: the nearest occupied cell, and the longest run of
/// cells known to be free, both divided by 4 m and at most 1. It lets a policy that has turned
/// away from a door remember where the door was.
///
/// The camera is assumed where the simulator mounts it on the abstract box: 0.23 m ahead of the
/// centre, 0.32 m above the floor, level (the concrete robot's stands 2 cm higher; the map's 3 m
/// range keeps a degree of trunk pitch from reading the floor as an obstacle).
class NavLocalMap final {
 public:
  static constexpr int kSectors = kNavMapDims / 2;
  NavLocalMap();
  void reset();
  /// Adds a depth frame (metres along the optical axis, row-major, `width` x `height`, square
  /// pixels, vertical field of view `fov_y_deg`) taken by the front camera of a robot at `pose`
  /// (x, y, yaw). Depths at or beyond `max_range_m` are "nothing there".
  void see(const Eigen::Vector3d& pose, const float* depth_m, int width, int height,
           double fov_y_deg, double max_range_m);
  /// kNavMapDims values for a robot at `pose`.
  void write(const Eigen::Vector3d& pose, float* out) const;
  /// 0 never seen, 1 free, 2 occupied: the cell holding world point `xy_m`.
  int state_at(const Eigen::Vector2d& xy_m) const;

  /// Distances to a goal over what this map knows, for the planner that sees no more than the
  /// camera did (NavTeacher::kSeen): occupied cells grown by the robot's radius are walls and
  /// cells never seen are free, the optimistic assumption of a robot exploring unknown rooms.
  class Field {
   public:
    bool valid() const { return !cost_.empty(); }  ///< false: the goal lies off the map
    /// Metres to the goal from `xy_m` (infinity when walled off or off the map).
    double distance_m(const Eigen::Vector2d& xy_m) const;
    /// Whether the robot's centre may stand at `xy_m` as far as the map knows.
    bool free_at(const Eigen::Vector2d& xy_m) const;
    const Eigen::Vector2d& goal_m() const { return goal_m_; }

   private:
    friend class NavLocalMap;
    const NavLocalMap* map_ = nullptr;
    Eigen::Vector2d goal_m_ = Eigen::Vector2d::Zero();
    static constexpr uint32_t kUnreached = std::numeric_limits<uint32_t>::max();
    // per cell, in hundredths of a metre (octile steps of 10 and 14 per 0.1 m cell); a cost
    // above settled_up_to_ is one the search stopped before settling: unknown
    std::vector<uint32_t> cost_;
    uint32_t settled_up_to_ = kUnreached;
    // a guided search (NavLocalMap::search): the cells within near_cost_ of this one only
    int near_cell_ = -1;
    uint32_t near_cost_ = 0;
    std::vector<uint8_t> blocked_;  // per cell
  };
  /// 8-connected Dijkstra (octile costs) from `goal_m` over the map's 200 x 200 cells, for a
  /// robot at `from_m` (the cells within 0.2 m of it count as open). With a finite
  /// `horizon_m` the search stops once it is that much farther from the goal than the robot's
  /// cell: the cells beyond are left at infinity.
  Field field_to(const Eigen::Vector2d& goal_m, const Eigen::Vector2d& from_m,
                 double robot_radius_m,
                 double horizon_m = std::numeric_limits<double>::infinity()) const;
  /// kNavPlanDims values: the way to `goal_m` over this map, as field_to sees it, for a robot at
  /// `pose`. For 16 bearings (sector 0 ahead, counting to the left, as write()) the distance
  /// the robot would gain by standing 0.5 m that way, divided by 0.5 m and clipped to [-1, 1]
  /// (-1 where it cannot stand), then the detour: how much longer the way is than the straight
  /// line, divided by 5 m and at most 1. Where the map knows no way (the goal off the map or
  /// walled off), the straight line stands in for it.
  void write_plan(const Eigen::Vector3d& pose, const Eigen::Vector2d& goal_m, float* out) const;

 private:
  int cell_index(const Eigen::Vector2d& xy_m) const;  // -1 outside
  /// field_to; with near_cost >= 0 the field holds only the cells within that octile cost
  /// (hundredths of a metre) of from_m's, each as field_to gives it, and the search goes toward
  /// them (far fewer cells settled: write_plan reads no others).
  Field search(const Eigen::Vector2d& goal_m, const Eigen::Vector2d& from_m, double robot_radius_m,
               double horizon_m, int near_cost) const;
  void mark(const Eigen::Vector2d& xy_m, int evidence);
  std::vector<uint8_t> cells_;  // 0 never seen; 1..15 evidence, occupied above kNeutral
  Eigen::Vector2d origin_m_ = Eigen::Vector2d::Zero();
  bool anchored_ = false;
};

/// What a navigation policy with memory remembers between its decisions, appended to the task
/// observation: the last two commands (v / 0.3 m/s, yaw rate / (pi/6) rad/s) and where the robot
/// stood 13, 39 and 130 decisions ago (1, 3 and 10 s at 13 Hz), in its current body frame and
/// divided by the distance full speed covers in that time. A reactive net on one depth frame
/// cannot tell a turn it has just begun from one it should begin, nor that it has stood in
/// front of the same furniture for ten seconds; these ten numbers tell it both. The paper's net
/// has no memory (task_dims 3); a checkpoint with task_dims kNavTaskDims + kNavMemoryDims has.
class NavMemory final {
 public:
  /// Forgets everything: a new episode.
  void reset();
  /// The decision just taken at `pose` (x, y, yaw): its command (v, yaw rate).
  void record(const Eigen::Vector3d& pose, double v_mps, double yaw_rad_s);
  /// kNavMemoryDims values for a robot now at `pose`. Before a lag's decisions have happened,
  /// its oldest pose stands in (the episode's start), so the numbers grow from zero.
  void write(const Eigen::Vector3d& pose, float* out) const;
  int decisions() const { return recorded_; }
  /// The front camera's frame for the decision about to be taken: it goes into the map once
  /// per decision (a second call before the next record() is ignored).
  void see(const Eigen::Vector3d& pose, const float* depth_m, int width, int height,
           double fov_y_deg, double max_range_m);
  /// What `kind` adds to the task observation (nav_task_dims(kind) - kNavTaskDims values) for a
  /// robot at `pose` going to `goal_m`. For the kinds that draw the map, see() must have taken
  /// this decision's frame first.
  void write_task(NavMemoryKind kind, const Eigen::Vector3d& pose, const Eigen::Vector2d& goal_m,
                  float* out) const;
  const NavLocalMap& map() const { return map_; }

 private:
  NavLocalMap map_;
  int seen_at_ = -1;                    // the decision count when see() last took a frame
  std::vector<Eigen::Vector3d> poses_;  // ring buffer of the last kLongestLag decision poses
  size_t next_ = 0;
  int recorded_ = 0;
  Eigen::Vector2d last_command_ = Eigen::Vector2d::Zero();
  Eigen::Vector2d command_before_ = Eigen::Vector2d::Zero();
};

/// Averages a `side_in` square frame down to `side_out` (a divisor of side_in) and maps depth
/// to [0.1, 1] (depth / kDepthFarM). Non-finite values count as far.
void depth_observation(const float* frame, int side_in, int side_out, float* out);

/// Geodesic distance to the goal, robust near obstacles: the centre of the robot may stand in a
/// cell the grid inflated; then the nearest reachable cell within 0.5 m plus the step to it.
double geodesic_distance(const sim::GeodesicField& field, const sim::OccupancyGrid& grid,
                         const Eigen::Vector2d& p_m);

/// A privileged planner that sees the scene's occupancy grid and the geodesic field: it heads
/// for the free point 0.6 m ahead that is closest to the goal and picks the action nearest to
/// that heading. It is what the policy is cloned from before PPO (the paper's "pretrained").
/// The planner's bearing alone: where expert_action turns to.
double expert_heading(const sim::GeodesicField& field, const sim::OccupancyGrid& grid,
                      const Eigen::Vector2d& p_m, double yaw_rad);
int expert_action(const sim::GeodesicField& field, const sim::OccupancyGrid& grid,
                  const Eigen::Vector2d& p_m, double yaw_rad, const NavActionGrid& actions);

/// One step's outcome.
struct NavStep {
  float reward = 0.0f;
  bool done = false;
  bool success = false;
  bool timeout = false;
  int collisions = 0;  ///< obstacles touched this step
  bool blocked = false;
};

/// What the trainer steps: the in-process NavEnv, or one that drives a sim_service over DDS.
/// An action is sent first and its outcome received after, so that the trainer can send to
/// every environment before it waits on any (sim_service processes then step in parallel).
class NavEnvironment {
 public:
  virtual ~NavEnvironment() = default;
  /// Starts an episode in a freshly generated scene.
  virtual void new_episode() = 0;
  virtual void send(int action, const NavActionGrid& actions) = 0;
  /// The outcome of the action sent; the caller must new_episode() after a done step.
  virtual NavStep receive() = 0;
  NavStep step(int action, const NavActionGrid& actions) {
    send(action, actions);
    return receive();
  }
  /// The current observation, written into depth_size^2 and NavEnvConfig::task_dims() floats.
  virtual void observe(float* depth, float* task) = 0;
  /// The privileged planner's action for the current state.
  virtual int expert(const NavActionGrid& actions) const = 0;
  virtual uint64_t scene_seed() const = 0;
  virtual int steps() const = 0;
  virtual double geodesic_start_m() const = 0;
  virtual double path_length_m() const = 0;
};

/// Scene seeds navigation training never draws: the validation scenes it keeps its best
/// checkpoint by (900000 on) and the unseen sets policies are scored on (950000, 960000-990149).
inline constexpr uint64_t kNavHeldOutSeedFirst = 900000;
inline constexpr uint64_t kNavHeldOutSeedEnd = 1000000;
/// The scene seeds NavEnv draws by default: [kNavTrainSeedFirst, kNavTrainSeedEnd), less the above.
inline constexpr uint64_t kNavTrainSeedFirst = 100000;
inline constexpr uint64_t kNavTrainSeedEnd = kNavTrainSeedFirst + 1000000;

/// Draws the next training scene seed from `state`: in [first, first + count), never a
/// held-out test seed nor one in [kNavHeldOutSeedFirst, kNavHeldOutSeedEnd).
uint64_t draw_training_scene_seed(uint64_t& state, uint64_t first, uint64_t count);

/// The reward of eq. 1-3 for one step and whether it ends the episode; `d_prev_m` is updated.
NavStep score_nav_step(const NavRewardConfig& w, double d_m, double* d_prev_m,
                       const Eigen::Vector2d& after, const Eigen::Vector2d& goal, int collisions,
                       bool blocked, int steps, int max_steps);

/// One training environment: scenes generated from seeds it draws itself.
class NavEnv final : public NavEnvironment {
 public:
  /// `seed` fixes the sequence of scenes and noise. Scene seeds are drawn from
  /// [first_scene_seed, first_scene_seed + scene_seed_count).
  NavEnv(const NavEnvConfig& config, uint64_t seed, uint64_t first_scene_seed = kNavTrainSeedFirst,
         uint64_t scene_seed_count = kNavTrainSeedEnd - kNavTrainSeedFirst);
  ~NavEnv();
  NavEnv(const NavEnv&) = delete;
  NavEnv& operator=(const NavEnv&) = delete;

  /// Starts an episode in a fresh generated scene (or `scene` when given). The world's noise
  /// (the people's walks, the camera's noise) is drawn from the environment's own sequence, or
  /// from `noise_seed` when given, so that an episode can repeat whatever ran before it.
  void reset(const std::optional<sim::Scene>& scene = std::nullopt,
             std::optional<uint64_t> noise_seed = std::nullopt);
  void new_episode() override { reset(); }
  /// Applies the action for one period when receive() asks for its outcome.
  void send(int action, const NavActionGrid& actions) override;
  NavStep receive() override;

  void observe(float* depth, float* task) override;
  /// With NavTeacher::kSeen, call it after observe(): the map must hold this decision's frame.
  int expert(const NavActionGrid& actions) const override;
  /// The planner's action for the box at `xy_yaw` in this scene, as it stands now. With
  /// `seen`, the planner knows that map instead of the scene's grid (NavTeacher::kSeen); the box
  /// sweep still probes the scene.
  int expert_at(const Eigen::Vector3d& xy_yaw, const NavActionGrid& actions,
                const NavLocalMap* seen = nullptr) const;
  /// Geodesic distance to the goal from `p_m` on the scene's grid (reward potential).
  double geodesic_at(const Eigen::Vector2d& p_m) const;

  const sim::Scene& scene() const;
  uint64_t scene_seed() const override { return scene_seed_; }
  int steps() const override { return steps_; }
  double geodesic_start_m() const override { return d_start_m_; }
  double path_length_m() const override { return path_m_; }
  Eigen::Vector3d pose() const;  ///< x, y, yaw
  Eigen::Vector2d goal_m() const { return goal_m_; }
  const NavEnvConfig& config() const { return config_; }
  const NavMemory& memory() const { return memory_; }

 private:
  void rebuild_field();
  void rebuild_expert_field();

  NavEnvConfig config_;
  std::unique_ptr<sim::SimWorld> world_;
  std::unique_ptr<sim::GeodesicField> field_;
  // the planner's own map: the small objects count as obstacles too, so that it walks around
  // them where it can (touching one costs reward) and over them only where it must
  std::unique_ptr<sim::OccupancyGrid> expert_grid_;
  std::unique_ptr<sim::GeodesicField> expert_field_;
  uint64_t rng_state_;
  uint64_t first_scene_seed_;
  uint64_t scene_seed_count_;
  uint64_t scene_seed_ = 0;
  int steps_ = 0;
  double d_prev_m_ = 0.0;
  double d_start_m_ = 0.0;
  double path_m_ = 0.0;
  double v_now_mps_ = 0.0;
  Eigen::Vector2d goal_m_ = Eigen::Vector2d::Zero();
  NavMemory memory_;
  std::vector<float> frame_;
  int pending_action_ = -1;
  const NavActionGrid* pending_actions_ = nullptr;
};

/// Success weighted by path length for one episode (Anderson et al. 2018).
double spl(bool success, double shortest_m, double taken_m);

}  // namespace quadnav::perception
