// The QP solver (hand-solved problems, ALGLIB, KKT, warm start) and the convex MPC (standing,
// trot, velocity and yaw tracking, timing, bad input).

#include <gtest/gtest.h>
#include <optimization.h>

#include <Eigen/Cholesky>
#include <Eigen/Geometry>
#include <unsupported/Eigen/MatrixFunctions>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <limits>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include "quadnav/controller/convex_mpc.hpp"
#include "quadnav/controller/qp_solver.hpp"

// Counting heap allocations: the executable's malloc interposes glibc's for every caller,
// Eigen's aligned_malloc and operator new included. Not with sanitizers, which own malloc.
#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
#define QUADNAV_COUNT_MALLOC 0
#else
#define QUADNAV_COUNT_MALLOC 1
namespace {
std::atomic<bool> g_count_mallocs{false};
std::atomic<long> g_mallocs{0};
}  // namespace
extern "C" void* __libc_malloc(size_t size);
extern "C" void* malloc(size_t size) noexcept {
  if (g_count_mallocs.load(std::memory_order_relaxed)) {
    g_mallocs.fetch_add(1, std::memory_order_relaxed);
  }
  return __libc_malloc(size);
}
#endif

namespace quadnav::controller {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr int kMpcVariables = 60;     // a trot: 2 stance legs x 3 forces x 10 steps
constexpr int kMpcConstraints = 100;  // 5 rows per stance foot and step
constexpr int kRandomProblems = 50;
constexpr double kMatchTol = 1e-5;

// --- QP helpers ---------------------------------------------------------------------------------

struct DenseQp {
  Eigen::MatrixXd h;
  Eigen::VectorXd g;
  Eigen::MatrixXd a;
  Eigen::VectorXd lb;
  Eigen::VectorXd ub;

  QpProblem view() const { return {h, g, a, lb, ub}; }
  double objective(const Eigen::VectorXd& x) const { return 0.5 * x.dot(h * x) + g.dot(x); }
};

// strictly convex, feasible by construction (around a random point), with many active rows: the
// unconstrained minimiser lies far outside; some rows one-sided, a few equalities
DenseQp random_qp(std::mt19937& rng, int n, int m) {
  std::normal_distribution<double> normal(0.0, 1.0);
  std::uniform_real_distribution<double> margin(0.1, 1.0);
  std::uniform_real_distribution<double> kind(0.0, 1.0);
  auto random_matrix = [&](int rows, int cols) {
    Eigen::MatrixXd r(rows, cols);
    for (int i = 0; i < r.size(); ++i) r.data()[i] = normal(rng);
    return r;
  };
  DenseQp qp;
  const Eigen::MatrixXd root = random_matrix(n, n);
  qp.h = root * root.transpose() / n + 0.1 * Eigen::MatrixXd::Identity(n, n);
  qp.g = 10.0 * random_matrix(n, 1);
  qp.a = random_matrix(m, n);
  const Eigen::VectorXd ax = qp.a * random_matrix(n, 1);
  qp.lb.resize(m);
  qp.ub.resize(m);
  for (int i = 0; i < m; ++i) {
    const double k = kind(rng);
    qp.lb[i] = k < 0.15 ? -kInf : ax[i] - margin(rng);
    qp.ub[i] = k > 0.85 ? kInf : ax[i] + margin(rng);
    if (k > 0.5 && k < 0.53) qp.lb[i] = qp.ub[i] = ax[i];
  }
  return qp;
}

// ALGLIB's dense interior-point solver as the reference
Eigen::VectorXd alglib_solve(const DenseQp& qp) {
  const auto n = static_cast<alglib::ae_int_t>(qp.h.rows());
  const auto m = static_cast<alglib::ae_int_t>(qp.a.rows());
  alglib::real_2d_array h;
  h.setlength(n, n);
  alglib::real_1d_array g;
  g.setlength(n);
  alglib::real_2d_array a;
  a.setlength(m, n);
  alglib::real_1d_array lb;
  lb.setlength(m);
  alglib::real_1d_array ub;
  ub.setlength(m);
  alglib::real_1d_array scale;
  scale.setlength(n);
  for (int i = 0; i < n; ++i) {
    g[i] = qp.g[i];
    scale[i] = 1.0;
    for (int j = 0; j < n; ++j) h[i][j] = qp.h(i, j);
  }
  for (int i = 0; i < m; ++i) {
    lb[i] = std::isinf(qp.lb[i]) ? alglib::fp_neginf : qp.lb[i];
    ub[i] = std::isinf(qp.ub[i]) ? alglib::fp_posinf : qp.ub[i];
    for (int j = 0; j < n; ++j) a[i][j] = qp.a(i, j);
  }
  alglib::minqpstate state;
  alglib::minqpcreate(n, state);
  alglib::minqpsetquadraticterm(state, h, false);
  alglib::minqpsetlinearterm(state, g);
  alglib::minqpsetlc2dense(state, a, lb, ub, m);
  alglib::minqpsetscale(state, scale);
  alglib::minqpsetalgodenseipm(state, 1e-12);
  alglib::minqpoptimize(state);
  alglib::real_1d_array x;
  alglib::minqpreport report;
  alglib::minqpresults(state, x, report);
  EXPECT_GT(report.terminationtype, 0) << "ALGLIB failed";
  Eigen::VectorXd out(n);
  for (int i = 0; i < n; ++i) out[i] = x[i];
  return out;
}

// stationarity, primal feasibility, dual signs and complementarity
void expect_kkt(const DenseQp& qp, const QpResult& result) {
  const Eigen::VectorXd x = result.x;
  const Eigen::VectorXd y = result.multipliers;
  const Eigen::VectorXd residual = qp.h * x + qp.g - qp.a.transpose() * y;
  const double scale = 1.0 + qp.g.lpNorm<Eigen::Infinity>();
  EXPECT_LT(residual.lpNorm<Eigen::Infinity>(), 1e-9 * scale);
  const Eigen::VectorXd ax = qp.a * x;
  constexpr double kFeasTol = 1e-8;
  for (int i = 0; i < ax.size(); ++i) {
    EXPECT_GE(ax[i], qp.lb[i] - kFeasTol) << "row " << i;
    EXPECT_LE(ax[i], qp.ub[i] + kFeasTol) << "row " << i;
    if (qp.lb[i] == qp.ub[i]) continue;  // an equality's multiplier has either sign
    if (y[i] > 0.0) {
      EXPECT_NEAR(ax[i], qp.lb[i], kFeasTol) << "row " << i;
    } else if (y[i] < 0.0) {
      EXPECT_NEAR(ax[i], qp.ub[i], kFeasTol) << "row " << i;
    }
  }
}

// --- QP tests -----------------------------------------------------------------------------------

TEST(QpSolverTest, UnconstrainedIsMinusHInverseG) {
  Eigen::MatrixXd h(3, 3);
  h << 4.0, 1.0, 0.5, 1.0, 3.0, 0.2, 0.5, 0.2, 2.0;
  const Eigen::Vector3d g(1.0, -2.0, 0.5);
  const Eigen::MatrixXd a(0, 3);
  const Eigen::VectorXd none(0);
  QpSolver solver(3, 0);
  const QpResult& result = solver.solve({h, g, a, none, none});
  ASSERT_EQ(result.status, QpStatus::kOptimal);
  const Eigen::Vector3d expected = -h.llt().solve(g);
  EXPECT_LT((result.x - expected).norm(), 1e-12);
  EXPECT_EQ(result.iterations, 0);
  EXPECT_EQ(result.active_set_size, 0);
}

TEST(QpSolverTest, SingleActiveUpperBound) {
  // min 1/2 |x|^2 - 2 x0 - 2 x1 with x0 <= 1: x = (1, 2), multiplier -1 on the upper side
  const Eigen::MatrixXd h = Eigen::MatrixXd::Identity(2, 2);
  const Eigen::Vector2d g(-2.0, -2.0);
  Eigen::MatrixXd a(1, 2);
  a << 1.0, 0.0;
  const Eigen::VectorXd lb = Eigen::VectorXd::Constant(1, -kInf);
  const Eigen::VectorXd ub = Eigen::VectorXd::Constant(1, 1.0);
  QpSolver solver(2, 1);
  const QpResult& result = solver.solve({h, g, a, lb, ub});
  ASSERT_EQ(result.status, QpStatus::kOptimal);
  EXPECT_NEAR(result.x[0], 1.0, 1e-12);
  EXPECT_NEAR(result.x[1], 2.0, 1e-12);
  EXPECT_EQ(result.active_set_size, 1);
  EXPECT_NEAR(result.multipliers[0], -1.0, 1e-12);
  ASSERT_EQ(solver.active_set().size(), 1u);
  EXPECT_EQ(solver.active_set()[0].bound, QpBound::kUpper);
}

TEST(QpSolverTest, SingleActiveLowerBound) {
  // min 1/2 |x|^2 + x0 with x0 >= 0.5 (and x0 <= 3): x = (0.5, 0)
  const Eigen::MatrixXd h = Eigen::MatrixXd::Identity(2, 2);
  const Eigen::Vector2d g(1.0, 0.0);
  Eigen::MatrixXd a(1, 2);
  a << 1.0, 0.0;
  const Eigen::VectorXd lb = Eigen::VectorXd::Constant(1, 0.5);
  const Eigen::VectorXd ub = Eigen::VectorXd::Constant(1, 3.0);
  QpSolver solver(2, 1);
  const QpResult& result = solver.solve({h, g, a, lb, ub});
  ASSERT_EQ(result.status, QpStatus::kOptimal);
  EXPECT_NEAR(result.x[0], 0.5, 1e-12);
  EXPECT_NEAR(result.x[1], 0.0, 1e-12);
  EXPECT_NEAR(result.multipliers[0], 1.5, 1e-12);
}

TEST(QpSolverTest, EqualityFromEqualBounds) {
  // min 1/2 |x|^2 with x0 + x1 = 1: x = (0.5, 0.5), multiplier 0.5
  const Eigen::MatrixXd h = Eigen::MatrixXd::Identity(2, 2);
  const Eigen::Vector2d g = Eigen::Vector2d::Zero();
  Eigen::MatrixXd a(1, 2);
  a << 1.0, 1.0;
  const Eigen::VectorXd bound = Eigen::VectorXd::Constant(1, 1.0);
  QpSolver solver(2, 1);
  const QpResult& result = solver.solve({h, g, a, bound, bound});
  ASSERT_EQ(result.status, QpStatus::kOptimal);
  EXPECT_NEAR(result.x[0], 0.5, 1e-12);
  EXPECT_NEAR(result.x[1], 0.5, 1e-12);
  EXPECT_NEAR(result.multipliers[0], 0.5, 1e-12);
  ASSERT_EQ(solver.active_set().size(), 1u);
  EXPECT_EQ(solver.active_set()[0].bound, QpBound::kEquality);
}

TEST(QpSolverTest, ContradictoryRowsAreInfeasible) {
  // x0 >= 1 and x0 + 0 x1 <= 0
  const Eigen::MatrixXd h = Eigen::MatrixXd::Identity(2, 2);
  const Eigen::Vector2d g(0.3, -0.1);
  Eigen::MatrixXd a(2, 2);
  a << 1.0, 0.0, 1.0, 0.0;
  const Eigen::Vector2d lb(1.0, -kInf);
  const Eigen::Vector2d ub(kInf, 0.0);
  QpSolver solver(2, 2);
  EXPECT_EQ(solver.solve({h, g, a, lb, ub}).status, QpStatus::kInfeasible);
  // a row with lb > ub
  const Eigen::Vector2d lb2(1.0, -kInf);
  const Eigen::Vector2d ub2(0.5, kInf);
  EXPECT_EQ(solver.solve({h, g, a, lb2, ub2}).status, QpStatus::kInfeasible);
}

TEST(QpSolverTest, IndefiniteAndNonFiniteInputsAreStatuses) {
  Eigen::MatrixXd h = Eigen::MatrixXd::Identity(2, 2);
  h(1, 1) = -1.0;
  const Eigen::Vector2d g(1.0, 1.0);
  const Eigen::MatrixXd a(0, 2);
  const Eigen::VectorXd none(0);
  QpSolver solver(2, 0);
  EXPECT_EQ(solver.solve({h, g, a, none, none}).status, QpStatus::kNotPositiveDefinite);
  h(1, 1) = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(solver.solve({h, g, a, none, none}).status, QpStatus::kInvalidInput);
  const Eigen::MatrixXd wrong(3, 3);
  EXPECT_EQ(solver.solve({wrong, g, a, none, none}).status, QpStatus::kInvalidInput);
}

TEST(QpSolverTest, IterationCapIsAStatus) {
  std::mt19937 rng(7);
  const DenseQp qp = random_qp(rng, kMpcVariables, kMpcConstraints);
  QpSolver solver(kMpcVariables, kMpcConstraints, QpSettings{.max_iterations = 2});
  const QpResult& result = solver.solve(qp.view());
  EXPECT_EQ(result.status, QpStatus::kMaxIterations);
  EXPECT_EQ(result.iterations, 2);
}

TEST(QpSolverTest, MatchesAlglibOnRandomMpcSizedProblems) {
  std::mt19937 rng(2018);
  QpSolver solver(kMpcVariables, kMpcConstraints);
  int total_iterations = 0;
  double worst_x_error = 0.0;
  for (int trial = 0; trial < kRandomProblems; ++trial) {
    const DenseQp qp = random_qp(rng, kMpcVariables, kMpcConstraints);
    const QpResult& result = solver.solve(qp.view());
    ASSERT_EQ(result.status, QpStatus::kOptimal) << "trial " << trial;
    total_iterations += result.iterations;
    const Eigen::VectorXd x = result.x;
    const Eigen::VectorXd reference = alglib_solve(qp);
    const double x_error = (x - reference).lpNorm<Eigen::Infinity>() /
                           std::max(1.0, reference.lpNorm<Eigen::Infinity>());
    EXPECT_LT(x_error, kMatchTol) << "trial " << trial;
    worst_x_error = std::max(worst_x_error, x_error);
    const double f = qp.objective(x);
    const double f_reference = qp.objective(reference);
    EXPECT_LT(std::abs(f - f_reference) / std::max(1.0, std::abs(f_reference)), kMatchTol)
        << "trial " << trial;
    EXPECT_LE(f, f_reference + 1e-9 * std::max(1.0, std::abs(f_reference))) << "trial " << trial;
    expect_kkt(qp, result);
  }
  std::printf("random 60x100 QPs: %.1f iterations on average, largest |x - x_alglib| %.1e\n",
              static_cast<double>(total_iterations) / kRandomProblems, worst_x_error);
}

TEST(QpSolverTest, WarmStartGivesTheSameAnswerInFewerIterations) {
  std::mt19937 rng(99);
  std::normal_distribution<double> noise(0.0, 0.05);
  QpSolver warm(kMpcVariables, kMpcConstraints);
  QpSolver cold(kMpcVariables, kMpcConstraints);
  int warm_iterations = 0;
  int cold_iterations = 0;
  for (int trial = 0; trial < 10; ++trial) {
    DenseQp qp = random_qp(rng, kMpcVariables, kMpcConstraints);
    ASSERT_EQ(warm.solve(qp.view()).status, QpStatus::kOptimal);
    // the same problem again: the active set is already right
    const QpResult& same = warm.solve(qp.view(), QpStart::kWarm);
    ASSERT_EQ(same.status, QpStatus::kOptimal);
    EXPECT_EQ(same.iterations, 0);
    // a nearby problem, as from one MPC call to the next
    for (int i = 0; i < qp.g.size(); ++i) qp.g[i] += noise(rng);
    const QpResult& w = warm.solve(qp.view(), QpStart::kWarm);
    ASSERT_EQ(w.status, QpStatus::kOptimal);
    const Eigen::VectorXd x_warm = w.x;
    warm_iterations += w.iterations;
    const QpResult& c = cold.solve(qp.view());
    ASSERT_EQ(c.status, QpStatus::kOptimal);
    cold_iterations += c.iterations;
    EXPECT_LT((x_warm - c.x).lpNorm<Eigen::Infinity>(), 1e-9);
    expect_kkt(qp, w);
  }
  std::printf("perturbed problems: %d warm vs %d cold iterations\n", warm_iterations,
              cold_iterations);
  EXPECT_LT(warm_iterations, cold_iterations);
}

TEST(QpSolverTest, BadGuessesAreHarmless) {
  std::mt19937 rng(5);
  const DenseQp qp = random_qp(rng, kMpcVariables, kMpcConstraints);
  QpSolver solver(kMpcVariables, kMpcConstraints);
  const Eigen::VectorXd expected = solver.solve(qp.view()).x;
  // every row at its lower bound, out-of-range rows, duplicates
  std::vector<QpActiveConstraint> guess;
  for (int i = -2; i < kMpcConstraints + 2; ++i)
    guess.push_back({i % kMpcConstraints, QpBound::kLower});
  guess.push_back({3, QpBound::kUpper});
  const QpResult& result = solver.solve(qp.view(), guess);
  ASSERT_EQ(result.status, QpStatus::kOptimal);
  EXPECT_LT((result.x - expected).lpNorm<Eigen::Infinity>(), 1e-9);
  expect_kkt(qp, result);
}

TEST(QpSolverTest, SolveDoesNotAllocateOnceSized) {
  if (!QUADNAV_COUNT_MALLOC) GTEST_SKIP() << "allocation counting is off under sanitizers";
  std::mt19937 rng(11);
  const DenseQp big = random_qp(rng, kMpcVariables, kMpcConstraints);
  const DenseQp small = random_qp(rng, 30, 40);
  QpSolver solver(kMpcVariables, kMpcConstraints);
#if QUADNAV_COUNT_MALLOC
  g_mallocs = 0;
  g_count_mallocs = true;
  const QpStatus s1 = solver.solve(big.view()).status;
  const QpStatus s2 = solver.solve(small.view()).status;
  const QpStatus s3 = solver.solve(big.view(), QpStart::kWarm).status;
  const QpStatus s4 = solver.solve(big.view(), QpStart::kWarm).status;
  g_count_mallocs = false;
  EXPECT_EQ(g_mallocs.load(), 0);
  EXPECT_EQ(s1, QpStatus::kOptimal);
  EXPECT_EQ(s2, QpStatus::kOptimal);
  EXPECT_EQ(s3, QpStatus::kOptimal);
  EXPECT_EQ(s4, QpStatus::kOptimal);
#endif
}

// --- MPC helpers --------------------------------------------------------------------------------

constexpr double kStandHeightM = 0.29;
constexpr double kHalfLengthM = 0.19;
constexpr double kHalfWidthM = 0.11;
constexpr int kTrotHalfPeriodSteps = 5;
constexpr double kTrotSpeedMps = 0.3;

using Contact = std::array<bool, kLegCount>;
constexpr Contact kAllFeet = {true, true, true, true};
constexpr Contact kDiagonalA = {true, false, false, true};  // FR + HL
constexpr Contact kDiagonalB = {false, true, true, false};  // FL + HR

std::array<Eigen::Vector3d, kLegCount> standing_feet_m() {
  return {Eigen::Vector3d(kHalfLengthM, -kHalfWidthM, -kStandHeightM),
          Eigen::Vector3d(kHalfLengthM, kHalfWidthM, -kStandHeightM),
          Eigen::Vector3d(-kHalfLengthM, -kHalfWidthM, -kStandHeightM),
          Eigen::Vector3d(-kHalfLengthM, kHalfWidthM, -kStandHeightM)};
}

MpcInput standing_input(const MpcConfig& config) {
  MpcInput input;
  input.state.p_world_m = Eigen::Vector3d(0.0, 0.0, kStandHeightM);
  input.r_feet_world_m = standing_feet_m();
  input.contact.assign(config.horizon, kAllFeet);
  set_velocity_reference(config, {.height_m = kStandHeightM}, input);
  return input;
}

// trot schedule starting `phase` steps into the period
std::vector<Contact> trot_schedule(const MpcConfig& config, int phase) {
  std::vector<Contact> contact(config.horizon);
  for (int k = 0; k < config.horizon; ++k) {
    contact[k] = ((k + phase) / kTrotHalfPeriodSteps) % 2 == 0 ? kDiagonalA : kDiagonalB;
  }
  return contact;
}

Eigen::Vector3d total_force_n(const MpcOutput& out) {
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  for (const auto& f : out.f_world_n) sum += f;
  return sum;
}

Eigen::Vector3d total_moment_nm(const MpcInput& input, const MpcOutput& out) {
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  for (int leg = 0; leg < kLegCount; ++leg) {
    sum += input.r_feet_world_m[leg].cross(out.f_world_n[leg]);
  }
  return sum;
}

void expect_within_pyramid(const MpcConfig& config, const MpcOutput& out) {
  constexpr double kTolN = 1e-6;
  for (int leg = 0; leg < kLegCount; ++leg) {
    const Eigen::Vector3d& f = out.f_world_n[leg];
    EXPECT_GE(f.z(), config.f_min_n - kTolN) << "leg " << leg;
    EXPECT_LE(f.z(), config.f_max_n + kTolN) << "leg " << leg;
    EXPECT_LE(std::abs(f.x()), config.mu * f.z() + kTolN) << "leg " << leg;
    EXPECT_LE(std::abs(f.y()), config.mu * f.z() + kTolN) << "leg " << leg;
  }
}

double percentile(std::vector<double> v, double q) {
  std::sort(v.begin(), v.end());
  return v[static_cast<size_t>(q * (v.size() - 1))];
}

// The textbook construction, independent of ConvexMpc's closed forms: A_d, B_d from the matrix
// exponential of [A B; 0 0] dt, B_qp from explicit powers of A_d, all 12 forces per step with the
// swing columns then removed, solved by ALGLIB. Returns the first step's forces.
std::array<Eigen::Vector3d, kLegCount> reference_mpc_forces(const MpcConfig& config,
                                                            const MpcInput& input) {
  constexpr int kStates = 13;
  const int horizon = config.horizon;
  const double yaw_rad = input.state.rpy_rad.z();
  const Eigen::Matrix3d rz = Eigen::AngleAxisd(yaw_rad, Eigen::Vector3d::UnitZ()).matrix();
  const Eigen::Matrix3d inertia_world = rz * config.inertia_body_kgm2 * rz.transpose();
  Eigen::MatrixXd continuous = Eigen::MatrixXd::Zero(kStates + 12, kStates + 12);
  continuous.block(0, 6, 3, 3) = rz.transpose();
  continuous.block(3, 9, 3, 3).setIdentity();
  continuous(11, 12) = 1.0;
  for (int leg = 0; leg < kLegCount; ++leg) {
    const Eigen::Vector3d& r = input.r_feet_world_m[leg];
    Eigen::Matrix3d r_cross;
    r_cross << 0, -r.z(), r.y(), r.z(), 0, -r.x(), -r.y(), r.x(), 0;
    continuous.block(6, kStates + 3 * leg, 3, 3) = inertia_world.inverse() * r_cross;
    continuous.block(9, kStates + 3 * leg, 3, 3) = Eigen::Matrix3d::Identity() / config.mass_kg;
  }
  const Eigen::MatrixXd discrete = (continuous * config.dt_s).exp();
  const Eigen::MatrixXd a_d = discrete.topLeftCorner(kStates, kStates);
  const Eigen::MatrixXd b_d = discrete.topRightCorner(kStates, 12);

  Eigen::VectorXd x0(kStates);
  x0 << input.state.rpy_rad, input.state.p_world_m, input.state.omega_world_rad_s,
      input.state.v_world_mps, -config.gravity_mps2;
  Eigen::MatrixXd a_qp(kStates * horizon, kStates);
  Eigen::MatrixXd b_qp = Eigen::MatrixXd::Zero(kStates * horizon, 12 * horizon);
  Eigen::MatrixXd power = Eigen::MatrixXd::Identity(kStates, kStates);
  for (int k = 0; k < horizon; ++k) {
    power = a_d * power;
    a_qp.middleRows(kStates * k, kStates) = power;
  }
  for (int k = 0; k < horizon; ++k) {
    Eigen::MatrixXd block = b_d;
    for (int j = k; j >= 0; --j) {
      b_qp.block(kStates * k, 12 * j, kStates, 12) = block;
      block = a_d * block;
    }
  }
  Eigen::VectorXd x_ref = Eigen::VectorXd::Zero(kStates * horizon);
  Eigen::VectorXd weights(kStates * horizon);
  for (int k = 0; k < horizon; ++k) {
    x_ref.segment(kStates * k, 12) = input.reference[k];
    x_ref[kStates * k + 12] = -config.gravity_mps2;
    for (int i = 0; i < 12; ++i) weights[kStates * k + i] = config.state_weights[i];
    weights[kStates * k + 12] = 0.0;
  }
  std::vector<int> columns;
  for (int k = 0; k < horizon; ++k) {
    for (int leg = 0; leg < kLegCount; ++leg) {
      if (!input.contact[k][leg]) continue;
      for (int axis = 0; axis < 3; ++axis) columns.push_back(12 * k + 3 * leg + axis);
    }
  }
  const int n = static_cast<int>(columns.size());
  Eigen::MatrixXd b_stance(kStates * horizon, n);
  for (int c = 0; c < n; ++c) b_stance.col(c) = b_qp.col(columns[c]);

  DenseQp qp;
  qp.h = 2.0 * (b_stance.transpose() * weights.asDiagonal() * b_stance +
                config.force_weight * Eigen::MatrixXd::Identity(n, n));
  qp.g = 2.0 * b_stance.transpose() * weights.asDiagonal() * (a_qp * x0 - x_ref);
  const int feet = n / 3;
  qp.a = Eigen::MatrixXd::Zero(5 * feet, n);
  qp.lb.resize(5 * feet);
  qp.ub.resize(5 * feet);
  for (int f = 0; f < feet; ++f) {
    for (int axis = 0; axis < 2; ++axis) {
      qp.a(5 * f + 2 * axis, 3 * f + axis) = 1.0;
      qp.a(5 * f + 2 * axis, 3 * f + 2) = -config.mu;
      qp.lb[5 * f + 2 * axis] = -kInf;
      qp.ub[5 * f + 2 * axis] = 0.0;
      qp.a(5 * f + 2 * axis + 1, 3 * f + axis) = 1.0;
      qp.a(5 * f + 2 * axis + 1, 3 * f + 2) = config.mu;
      qp.lb[5 * f + 2 * axis + 1] = 0.0;
      qp.ub[5 * f + 2 * axis + 1] = kInf;
    }
    qp.a(5 * f + 4, 3 * f + 2) = 1.0;
    qp.lb[5 * f + 4] = config.f_min_n;
    qp.ub[5 * f + 4] = config.f_max_n;
  }
  const Eigen::VectorXd solution = alglib_solve(qp);
  std::array<Eigen::Vector3d, kLegCount> forces = zero_leg_vectors();
  for (int c = 0; c < n; c += 3) {
    if (columns[c] >= 12) break;
    forces[columns[c] / 3] = solution.segment<3>(c);
  }
  return forces;
}

// --- MPC tests ----------------------------------------------------------------------------------

TEST(ConvexMpcTest, MatchesTheTextbookCondensingSolvedByAlglib) {
  const MpcConfig config;
  std::mt19937 rng(26);
  std::normal_distribution<double> noise(0.0, 1.0);
  const double weight_n = config.mass_kg * config.gravity_mps2;
  int binding = 0;
  for (int trial = 0; trial < 12; ++trial) {
    ConvexMpc mpc(config);
    MpcInput input = standing_input(config);
    input.state.rpy_rad = Eigen::Vector3d(0.05 * noise(rng), 0.05 * noise(rng), noise(rng));
    input.state.omega_world_rad_s = 0.3 * Eigen::Vector3d(noise(rng), noise(rng), noise(rng));
    input.state.v_world_mps = 0.3 * Eigen::Vector3d(noise(rng), noise(rng), noise(rng));
    const Eigen::Matrix3d rz =
        Eigen::AngleAxisd(input.state.rpy_rad.z(), Eigen::Vector3d::UnitZ()).matrix();
    for (auto& r : input.r_feet_world_m)
      r = rz * r + 0.03 * Eigen::Vector3d(noise(rng), noise(rng), 0);
    if (trial % 3 != 0) input.contact = trot_schedule(config, trial);
    // up to hard sideways commands, where the friction pyramid binds
    const MpcVelocityCommand command{.v_forward_mps = 0.5 * noise(rng),
                                     .v_lateral_mps = 0.4 * trial * noise(rng),
                                     .yaw_rate_rad_s = 0.5 * noise(rng),
                                     .height_m = kStandHeightM + 0.02 * noise(rng)};
    set_velocity_reference(config, command, input);
    const MpcOutput out = mpc.solve(input);
    ASSERT_EQ(out.status, MpcStatus::kOptimal) << "trial " << trial;
    binding += out.qp_iterations > 0 ? 1 : 0;
    const auto expected = reference_mpc_forces(config, input);
    for (int leg = 0; leg < kLegCount; ++leg) {
      EXPECT_LT((out.f_world_n[leg] - expected[leg]).norm(), 1e-5 * weight_n)
          << "trial " << trial << " leg " << leg;
    }
  }
  EXPECT_GT(binding, 3);  // the comparison covers solves with active rows
}

TEST(ConvexMpcTest, ConfigValidationNamesTheField) {
  auto message = [](MpcConfig config) -> std::string {
    try {
      ConvexMpc mpc(config);
    } catch (const std::invalid_argument& e) {
      return e.what();
    }
    return "";
  };
  MpcConfig config;
  config.mu = -0.1;
  EXPECT_NE(message(config).find("MpcConfig.mu"), std::string::npos);
  config = {};
  config.force_weight = 0.0;
  EXPECT_NE(message(config).find("force_weight"), std::string::npos);
  config = {};
  config.inertia_body_kgm2(2, 2) = -1.0;
  EXPECT_NE(message(config).find("inertia_body_kgm2"), std::string::npos);
  config = {};
  config.state_weights[4] = -1.0;
  EXPECT_NE(message(config).find("state_weights[4]"), std::string::npos);
  config = {};
  config.f_max_n = 0.0;
  EXPECT_NE(message(config).find("f_max_n"), std::string::npos);
  config = {};
  config.horizon = 0;
  EXPECT_NE(message(config).find("horizon"), std::string::npos);
  EXPECT_EQ(message(MpcConfig{}), "");
}

TEST(ConvexMpcTest, StandingAtRestCarriesTheWeight) {
  const MpcConfig config;
  ConvexMpc mpc(config);
  const MpcInput input = standing_input(config);
  const MpcOutput out = mpc.solve(input);
  ASSERT_EQ(out.status, MpcStatus::kOptimal);
  EXPECT_EQ(out.qp_variables, 120);
  EXPECT_EQ(out.qp_constraints, 200);
  const double weight_n = config.mass_kg * config.gravity_mps2;
  const Eigen::Vector3d total = total_force_n(out);
  EXPECT_NEAR(total.z(), weight_n, 0.02 * weight_n);
  for (int leg = 0; leg < kLegCount; ++leg) {
    EXPECT_LT(out.f_world_n[leg].head<2>().norm(), 0.01 * weight_n) << "leg " << leg;
    EXPECT_GT(out.f_world_n[leg].z(), 0.2 * weight_n) << "leg " << leg;
  }
  expect_within_pyramid(config, out);
  EXPECT_EQ(mpc.failures(), 0);
}

TEST(ConvexMpcTest, TrotGivesSwingLegsExactlyZero) {
  const MpcConfig config;
  ConvexMpc mpc(config);
  MpcInput input = standing_input(config);
  input.contact = trot_schedule(config, 0);
  const MpcOutput out = mpc.solve(input);
  ASSERT_EQ(out.status, MpcStatus::kOptimal);
  EXPECT_EQ(out.qp_variables, kMpcVariables);
  EXPECT_EQ(out.qp_constraints, kMpcConstraints);
  for (int leg : {kFrontLeft, kHindRight}) {
    EXPECT_EQ(out.f_world_n[leg], Eigen::Vector3d::Zero()) << "leg " << leg;
  }
  for (int leg : {kFrontRight, kHindLeft}) EXPECT_GT(out.f_world_n[leg].z(), 0.0);
  const double weight_n = config.mass_kg * config.gravity_mps2;
  EXPECT_NEAR(total_force_n(out).z(), weight_n, 0.1 * weight_n);
  expect_within_pyramid(config, out);

  // half a period later the other diagonal carries the robot
  input.contact = trot_schedule(config, kTrotHalfPeriodSteps);
  const MpcOutput other = mpc.solve(input);
  ASSERT_EQ(other.status, MpcStatus::kOptimal);
  for (int leg : {kFrontRight, kHindLeft}) {
    EXPECT_EQ(other.f_world_n[leg], Eigen::Vector3d::Zero()) << "leg " << leg;
  }
}

TEST(ConvexMpcTest, ForwardCommandFromRestPushesForward) {
  const MpcConfig config;
  ConvexMpc mpc(config);
  MpcInput input = standing_input(config);
  set_velocity_reference(config, {.v_forward_mps = 0.5, .height_m = kStandHeightM}, input);
  const MpcOutput out = mpc.solve(input);
  ASSERT_EQ(out.status, MpcStatus::kOptimal);
  EXPECT_GT(total_force_n(out).x(), 1.0);
  EXPECT_NEAR(total_force_n(out).y(), 0.0, 1e-6);
  expect_within_pyramid(config, out);

  // facing +y, forward is +y in the world
  input.state.rpy_rad.z() = M_PI / 2;
  set_velocity_reference(config, {.v_forward_mps = 0.5, .height_m = kStandHeightM}, input);
  const MpcOutput turned = mpc.solve(input);
  ASSERT_EQ(turned.status, MpcStatus::kOptimal);
  EXPECT_GT(total_force_n(turned).y(), 1.0);
}

TEST(ConvexMpcTest, YawErrorGivesACorrectingMoment) {
  const MpcConfig config;
  ConvexMpc mpc(config);
  MpcInput input = standing_input(config);
  for (auto& target : input.reference) target[2] = 0.2;  // want +0.2 rad of yaw
  const MpcOutput left = mpc.solve(input);
  ASSERT_EQ(left.status, MpcStatus::kOptimal);
  EXPECT_GT(total_moment_nm(input, left).z(), 0.1);
  for (auto& target : input.reference) target[2] = -0.2;
  const MpcOutput right = mpc.solve(input);
  ASSERT_EQ(right.status, MpcStatus::kOptimal);
  EXPECT_LT(total_moment_nm(input, right).z(), -0.1);
  expect_within_pyramid(config, right);
}

TEST(ConvexMpcTest, YawedRobotGetsRotatedForces) {
  // the same scene turned by 0.7 rad about z: the forces turn with it (with a friction
  // coefficient high enough that the pyramid, which is not rotation invariant, never binds)
  MpcConfig config;
  config.mu = 10.0;
  ConvexMpc mpc(config);
  MpcInput input = standing_input(config);
  input.contact = trot_schedule(config, 2);
  // small disturbances
  input.state.v_world_mps = Eigen::Vector3d(0.05, 0.01, 0.0);
  input.state.omega_world_rad_s = Eigen::Vector3d(0.02, -0.02, 0.05);
  set_velocity_reference(config, {.v_forward_mps = 0.1, .height_m = kStandHeightM}, input);
  const MpcOutput straight = mpc.solve(input);

  const double yaw_rad = 0.7;
  const Eigen::Matrix3d rot = Eigen::AngleAxisd(yaw_rad, Eigen::Vector3d::UnitZ()).matrix();
  input.state.rpy_rad.z() = yaw_rad;
  input.state.v_world_mps = rot * input.state.v_world_mps;
  input.state.omega_world_rad_s = rot * input.state.omega_world_rad_s;
  for (auto& r : input.r_feet_world_m) r = rot * r;
  set_velocity_reference(config, {.v_forward_mps = 0.1, .height_m = kStandHeightM}, input);
  const MpcOutput turned = mpc.solve(input);
  ASSERT_EQ(straight.status, MpcStatus::kOptimal);
  ASSERT_EQ(turned.status, MpcStatus::kOptimal);
  for (int leg = 0; leg < kLegCount; ++leg) {
    EXPECT_LT((turned.f_world_n[leg] - rot * straight.f_world_n[leg]).norm(), 1e-6) << leg;
  }
}

TEST(ConvexMpcTest, NanStateGivesTheFallbackNeverNan) {
  const MpcConfig config;
  ConvexMpc mpc(config);
  MpcInput input = standing_input(config);
  // first without a previous solution: m g split equally
  input.state.v_world_mps.x() = std::numeric_limits<double>::quiet_NaN();
  const MpcOutput first = mpc.solve(input);
  EXPECT_EQ(first.status, MpcStatus::kInvalidInput);
  EXPECT_EQ(mpc.failures(), 1);
  const double weight_n = config.mass_kg * config.gravity_mps2;
  for (const auto& f : first.f_world_n) {
    ASSERT_TRUE(f.allFinite());
    EXPECT_NEAR(f.z(), weight_n / kLegCount, 1e-9);
  }

  // after a good trot solve: the previous forces scaled to m g
  input = standing_input(config);
  input.contact = trot_schedule(config, 0);
  const MpcOutput good = mpc.solve(input);
  ASSERT_EQ(good.status, MpcStatus::kOptimal);
  input.state.rpy_rad.y() = std::numeric_limits<double>::quiet_NaN();
  const MpcOutput bad = mpc.solve(input);
  EXPECT_EQ(bad.status, MpcStatus::kInvalidInput);
  EXPECT_EQ(mpc.failures(), 2);
  const double scale = weight_n / total_force_n(good).z();
  for (int leg = 0; leg < kLegCount; ++leg) {
    ASSERT_TRUE(bad.f_world_n[leg].allFinite());
    EXPECT_LT((bad.f_world_n[leg] - scale * good.f_world_n[leg]).norm(), 1e-9) << leg;
  }
  EXPECT_NEAR(total_force_n(bad).z(), weight_n, 1e-9);

  // the other diagonal: the previous forces do not apply, so an equal split
  const auto other = mpc.fallback(kDiagonalB);
  EXPECT_EQ(other[kFrontRight], Eigen::Vector3d::Zero());
  EXPECT_NEAR(other[kFrontLeft].z(), weight_n / 2, 1e-9);

  // a wrong-sized schedule is a status too
  input = standing_input(config);
  input.contact.pop_back();
  EXPECT_EQ(mpc.solve(input).status, MpcStatus::kInvalidInput);
  EXPECT_EQ(mpc.failures(), 3);
}

TEST(ConvexMpcTest, QpFailureFallsBack) {
  MpcConfig config;
  config.qp_max_iterations = 1;
  ConvexMpc mpc(config);
  MpcInput input = standing_input(config);
  input.contact = trot_schedule(config, 0);
  // a hard sideways command needs many friction rows: more than one iteration
  set_velocity_reference(config, {.v_lateral_mps = 3.0, .height_m = kStandHeightM}, input);
  const MpcOutput out = mpc.solve(input);
  EXPECT_EQ(out.status, MpcStatus::kSolverFailed);
  EXPECT_EQ(out.qp_status, QpStatus::kMaxIterations);
  EXPECT_EQ(mpc.failures(), 1);
  const double weight_n = config.mass_kg * config.gravity_mps2;
  EXPECT_NEAR(out.f_world_n[kFrontRight].z(), weight_n / 2, 1e-9);
  EXPECT_EQ(out.f_world_n[kFrontLeft], Eigen::Vector3d::Zero());
}

struct TimingSummary {
  double total_p50_us = 0.0;
  long mallocs = 0;
  int warm = 0;
};

struct CallTimes {
  std::vector<double> build_us;
  std::vector<double> solve_us;
  std::vector<double> total_us;
};

// 1000 trot calls with the schedule moving on one step per call, as in the controller (so the
// QP is warm-started from the shifted active set), then the same inputs each on a fresh MPC
// (cold). Each sequence runs kRepeats times and every call keeps its fastest time: the work is
// deterministic, and this removes the scheduler's preemptions on a shared machine.
TimingSummary time_trot(const char* name, const MpcVelocityCommand& command) {
  constexpr int kCalls = 1000;
  constexpr int kRepeats = 5;
  const MpcConfig config;
  std::mt19937 rng(3);
  std::normal_distribution<double> noise(0.0, 1.0);
  auto noisy = [&](double scale) {
    return Eigen::Vector3d(scale * noise(rng), scale * noise(rng), scale * noise(rng));
  };
  std::vector<MpcInput> inputs;
  for (int call = 0; call < kCalls; ++call) {
    MpcInput input = standing_input(config);
    input.state.rpy_rad = noisy(0.02);
    input.state.p_world_m += noisy(0.01);
    input.state.omega_world_rad_s = noisy(0.1);
    input.state.v_world_mps = Eigen::Vector3d(kTrotSpeedMps, 0.0, 0.0) + noisy(0.05);
    for (auto& r : input.r_feet_world_m) r.head<2>() += noisy(0.02).head<2>();
    input.contact = trot_schedule(config, call % (2 * kTrotHalfPeriodSteps));
    set_velocity_reference(config, command, input);
    inputs.push_back(input);
  }
  const std::vector<double> unset(kCalls, std::numeric_limits<double>::infinity());
  CallTimes warm{unset, unset, unset};
  CallTimes cold{unset, unset, unset};
  TimingSummary summary;
  double warm_iterations = 0.0;
  double cold_iterations = 0.0;
  for (int repeat = 0; repeat < kRepeats; ++repeat) {
    ConvexMpc mpc(config);
    summary.warm = 0;
    warm_iterations = 0.0;
#if QUADNAV_COUNT_MALLOC
    g_mallocs = 0;
    g_count_mallocs = true;
#endif
    for (int call = 0; call < kCalls; ++call) {
      const auto start = std::chrono::steady_clock::now();
      const MpcOutput out = mpc.solve(inputs[call]);
      const auto end = std::chrono::steady_clock::now();
      EXPECT_EQ(out.status, MpcStatus::kOptimal);
      const double total_us = std::chrono::duration<double, std::micro>(end - start).count();
      warm.build_us[call] = std::min(warm.build_us[call], out.build_us);
      warm.solve_us[call] = std::min(warm.solve_us[call], out.solve_us);
      warm.total_us[call] = std::min(warm.total_us[call], total_us);
      summary.warm += out.warm_started ? 1 : 0;
      warm_iterations += out.qp_iterations;
    }
#if QUADNAV_COUNT_MALLOC
    g_count_mallocs = false;
    summary.mallocs = std::max(summary.mallocs, g_mallocs.load());
#endif
    cold_iterations = 0.0;
    for (int call = 0; call < kCalls; ++call) {
      ConvexMpc fresh(config);
      const MpcOutput out = fresh.solve(inputs[call]);
      EXPECT_EQ(out.status, MpcStatus::kOptimal);
      cold.build_us[call] = std::min(cold.build_us[call], out.build_us);
      cold.solve_us[call] = std::min(cold.solve_us[call], out.solve_us);
      cold_iterations += out.qp_iterations;
    }
  }
  summary.total_p50_us = percentile(warm.total_us, 0.5);
  std::printf(
      "%s, warm: build p50 %.1f us p99 %.1f us | solve p50 %.1f us p99 %.1f us | "
      "call p50 %.1f us p99 %.1f us | %.1f iterations\n",
      name, percentile(warm.build_us, 0.5), percentile(warm.build_us, 0.99),
      percentile(warm.solve_us, 0.5), percentile(warm.solve_us, 0.99), summary.total_p50_us,
      percentile(warm.total_us, 0.99), warm_iterations / kCalls);
  std::printf(
      "%s, cold: build p50 %.1f us p99 %.1f us | solve p50 %.1f us p99 %.1f us | "
      "%.1f iterations\n",
      name, percentile(cold.build_us, 0.5), percentile(cold.build_us, 0.99),
      percentile(cold.solve_us, 0.5), percentile(cold.solve_us, 0.99), cold_iterations / kCalls);
  return summary;
}

// How long the solves take is bench/controller's (mpc_p99_us < 2000, measured there); here,
// that a trot's solves never allocate and each warm-starts from the one before. The times are
// printed, not asserted: a sanitizer build or a loaded machine would fail a timed test.
TEST(ConvexMpcTest, TrotSolvesWithoutAllocatingAndWarmStarts) {
  const TimingSummary walk =
      time_trot("trot 0.3 m/s",
                {.v_forward_mps = kTrotSpeedMps, .yaw_rate_rad_s = 0.2, .height_m = kStandHeightM});
  // asked for 1 m/s sideways while trotting forward: the friction pyramid binds
  const TimingSummary push =
      time_trot("trot, 1 m/s sideways asked",
                {.v_forward_mps = kTrotSpeedMps, .v_lateral_mps = 1.0, .height_m = kStandHeightM});
  for (const TimingSummary& t : {walk, push}) {
    EXPECT_EQ(t.mallocs, 0);
    EXPECT_GT(t.warm, 900);  // every call after the first follows the previous one's schedule
  }
}

}  // namespace
}  // namespace quadnav::controller
