#pragma once
// The single-rigid-body convex MPC of Di Carlo et al. (IROS 2018): stance-foot ground reaction
// forces from a condensed QP over the horizon.

#include <Eigen/Core>

#include <array>
#include <cstdint>
#include <vector>

#include "quadnav/controller/legs.hpp"
#include "quadnav/controller/qp_solver.hpp"

namespace quadnav::controller {

/// A body state or target, [rpy_rad (3), p_world_m (3), omega_world_rad_s (3), v_world_mps (3)].
using MpcStateVector = Eigen::Matrix<double, 12, 1>;

struct MpcConfig {
  int horizon = 10;     ///< steps
  double dt_s = 0.026;  ///< step length: 13 control ticks of 2 ms
  double mu = 0.4;      ///< friction coefficient of the pyramid |f_x|, |f_y| <= mu f_z
  double f_min_n = 0.0;
  double f_max_n = 120.0;
  double mass_kg = 9.0;
  /// Body-frame inertia about the COM. MIT's MPC inflates the mini cheetah's trunk inertia
  /// diag(0.011253, 0.036203, 0.042673) to account for the legs; these are its values.
  Eigen::Matrix3d inertia_body_kgm2 = Eigen::Vector3d(0.07, 0.26, 0.242).asDiagonal();
  /// Diagonal weights on the state error, in MpcStateVector order.
  std::array<double, 12> state_weights = {0.25, 0.25, 10.0, 2.0, 2.0, 50.0,
                                          0.0,  0.0,  0.3,  0.2, 0.2, 0.1};
  double force_weight = 1e-6;  ///< weight on |f|^2 (N^-2); > 0 keeps the QP strictly convex
  double gravity_mps2 = 9.81;
  int qp_max_iterations = 1000;  ///< active-set changes per solve
};

/// Throws std::invalid_argument naming the first bad field ("MpcConfig.mu must be ...").
void validate(const MpcConfig& config);

/// The body's current state.
struct MpcState {
  Eigen::Vector3d rpy_rad = Eigen::Vector3d::Zero();
  Eigen::Vector3d p_world_m = Eigen::Vector3d::Zero();  ///< COM position
  Eigen::Vector3d omega_world_rad_s = Eigen::Vector3d::Zero();
  Eigen::Vector3d v_world_mps = Eigen::Vector3d::Zero();
};

struct MpcInput {
  MpcState state;
  /// Targets for the states after steps 1..horizon (reference[k] is the state after step k+1).
  std::vector<MpcStateVector> reference;
  /// Foot minus COM in the world frame, held over the horizon.
  std::array<Eigen::Vector3d, kLegCount> r_feet_world_m = zero_leg_vectors();
  /// contact[k][leg]: the leg is in stance during step k (k = 0..horizon-1).
  std::vector<std::array<bool, kLegCount>> contact;
};

/// A velocity command in the yaw frame at a fixed COM height.
struct MpcVelocityCommand {
  double v_forward_mps = 0.0;
  double v_lateral_mps = 0.0;
  double yaw_rate_rad_s = 0.0;
  double height_m = 0.0;  ///< COM height above the world origin
};

/// Fills input.reference (horizon entries) from `command` the way Cheetah-Software does: zero
/// roll and pitch, the yaw and the horizontal position integrated from input.state at the
/// commanded rates (the velocity rotated into the world by the current yaw), z at height_m.
void set_velocity_reference(const MpcConfig& config, const MpcVelocityCommand& command,
                            MpcInput& input);

enum class MpcStatus {
  kOptimal,       ///< forces from the QP
  kInvalidInput,  ///< wrong sizes or NaN/inf in the input: fallback forces
  kSolverFailed,  ///< the QP did not reach its optimum (see qp_status): fallback forces
};

struct MpcOutput {
  /// Force on the ground at each foot for the first step, world frame (zero for swing legs).
  std::array<Eigen::Vector3d, kLegCount> f_world_n = zero_leg_vectors();
  MpcStatus status = MpcStatus::kInvalidInput;
  QpStatus qp_status = QpStatus::kInvalidInput;
  int qp_iterations = 0;
  int qp_variables = 0;
  int qp_constraints = 0;
  bool warm_started = false;  ///< the QP started from the previous call's active set
  double build_us = 0.0;      ///< input checks, dynamics, condensing
  double solve_us = 0.0;      ///< the QP
};

/// State x = [rpy, p, omega_world, v, -g] (13). With roll and pitch small, rpy' = R_z(yaw)'
/// omega, and the dynamics are linear in x and the foot forces f (Di Carlo et al.):
///   x' = A x + B f,  omega' = I_w^-1 sum r_i x f_i,  v' = sum f_i / m - g e_z,
/// with I_w = R_z I_body R_z' at the current yaw and r_i the feet relative to the COM.
/// A is nilpotent (A^3 = 0: omega -> rpy, v -> p, g -> v_z -> p_z, nothing feeds omega or g),
/// so the zero-order-hold discretisation is exact in closed form: A_d = I + A dt + A^2 dt^2/2,
/// B_d = (I dt + A dt^2/2) B (A^2 B = 0). This is what a matrix exponential of [A B; 0 0] would
/// give, without computing one, and it keeps the dt^2/2 effect of the forces on p and rpy and the
/// exact gravity drop that a first-order (Euler) A_d = I + A dt would lose.
///
/// Condensing: x_{k+1} = A_d^{k+1} x_0 + sum_{j<=k} A_d^{k-j} B_d f_j. Only stance-leg forces are
/// variables (a trot: 2 legs x 3 x 10 = 60), so the QP is 1/2 F'HF + g'F with
/// H = 2 (B_qp' L B_qp + alpha I), g = 2 B_qp' L (A_qp x_0 - x_ref), L diagonal. B_qp is block
/// Toeplitz in the powers A_d^i B_d, and with A nilpotent those are affine in i:
/// A_d^i = I + i dt A + (i dt)^2/2 A^2 and A^2 B_d = 0 give A_d^i B_d = U + i V, U = B_d,
/// V = dt A B_d. So every 12x12 block of B_qp' L B_qp is a combination of U'LU, U'LV, V'LV with
/// sums of s and s^2 as coefficients: three small products per call, then a gather of the stance
/// 3x3 blocks, and the gradient from two suffix sums. This relies on B being the same at every
/// step (the feet and the yaw held over the horizon, as in the paper). Rows per stance foot and
/// step: f_x -+ mu f_z, f_y -+ mu f_z against 0, and f_min <= f_z <= f_max (5 rows; a trot has
/// 100).
///
/// The QP is warm-started from the previous optimal active set when the contact schedule is
/// unchanged, or from it shifted by one step when the schedule moved on by one step (the usual
/// case at one MPC solve per step). When the input is bad or the QP fails, solve() returns
/// fallback() and counts a failure. solve() allocates nothing once constructed and never throws.
class ConvexMpc final {
 public:
  /// Throws std::invalid_argument (see validate()).
  explicit ConvexMpc(const MpcConfig& config);

  ConvexMpc(const ConvexMpc&) = delete;
  ConvexMpc& operator=(const ConvexMpc&) = delete;
  ConvexMpc(ConvexMpc&&) = delete;
  ConvexMpc& operator=(ConvexMpc&&) = delete;

  MpcOutput solve(const MpcInput& input);

  /// Forces when the QP cannot be used: the last optimal first-step forces scaled so that their
  /// z components sum to m g, when every stance leg carried force then; otherwise m g split
  /// equally over the stance legs. Each leg's f_z stays within f_max; swing legs get zero.
  std::array<Eigen::Vector3d, kLegCount> fallback(const std::array<bool, kLegCount>& stance) const;

  /// Solves that returned fallback forces.
  int64_t failures() const { return failures_; }
  const MpcConfig& config() const { return config_; }

 private:
  bool input_ok(const MpcInput& input) const;
  void build_dynamics(const MpcInput& input);
  void build_condensed(const MpcInput& input);
  void build_constraints(int blocks);
  int warm_start_guess(const MpcInput& input);
  void remember(const MpcInput& input, const MpcOutput& output);
  MpcOutput fail(MpcOutput output, MpcStatus status, const std::array<bool, kLegCount>& stance);

  using StateMatrix = Eigen::Matrix<double, 13, 13>;
  using InputMatrix = Eigen::Matrix<double, 13, 12>;
  using BlockMatrix = Eigen::Matrix<double, 12, 12>;
  using StateVector = Eigen::Matrix<double, 13, 1>;
  using ForceVector = Eigen::Matrix<double, 12, 1>;

  MpcConfig config_;
  Eigen::Matrix3d inertia_body_inv_;
  StateVector weights_;
  QpSolver qp_;

  StateMatrix a_d_;
  InputMatrix u_;                       // B_d
  InputMatrix v_;                       // dt A B_d, so that A_d^i B_d = U + i V
  BlockMatrix uu_;                      // U'LU
  BlockMatrix uv_;                      // U'LV
  BlockMatrix vv_;                      // V'LV
  std::vector<ForceVector> grad_full_;  // gradient per step, all 12 forces
  std::vector<StateVector> l_error_;    // L (A_d^{k+1} x_0 - x_ref,k)
  std::vector<int> block_step_;         // per decision block (3 forces): its step
  std::vector<int> block_leg_;          // and its leg
  int blocks_ = 0;
  int constraint_blocks_ = -1;  // the block count the rows of a_, lb_, ub_ were built for

  Eigen::MatrixXd h_;
  Eigen::VectorXd g_;
  Eigen::MatrixXd a_;
  Eigen::VectorXd lb_;
  Eigen::VectorXd ub_;

  std::vector<std::array<bool, kLegCount>> previous_contact_;
  std::vector<QpActiveConstraint> previous_active_;
  std::vector<QpActiveConstraint> guess_;
  int previous_active_size_ = 0;
  bool has_previous_qp_ = false;
  std::array<Eigen::Vector3d, kLegCount> previous_f_world_n_ = zero_leg_vectors();
  bool has_previous_f_ = false;
  int64_t failures_ = 0;
};

}  // namespace quadnav::controller
