#pragma once
// A dense convex QP solver (Goldfarb-Idnani dual active set) for small problems such as the MPC.

#include <Eigen/Core>

#include <cstdint>
#include <span>
#include <vector>

namespace quadnav::controller {

/// How a solve ended.
enum class QpStatus {
  kOptimal,              ///< x is the minimiser; every row holds to the feasibility tolerance
  kInfeasible,           ///< no x satisfies lb <= A x <= ub (a row with lb > ub counts too)
  kMaxIterations,        ///< the iteration cap was hit; x may still violate rows
  kNotPositiveDefinite,  ///< the Cholesky factorisation of H failed or is numerically singular
  kInvalidInput,         ///< sizes disagree, NaN/inf in g, A or H's lower triangle, NaN bound
};

/// Which side of a row an active constraint holds.
enum class QpBound : int8_t {
  kLower,     ///< a_i x = lb_i
  kUpper,     ///< a_i x = ub_i
  kEquality,  ///< lb_i == ub_i; always active, its multiplier has either sign
};

/// One constraint of the active set.
struct QpActiveConstraint {
  int row = 0;
  QpBound bound = QpBound::kLower;
};

/// minimize 1/2 x'Hx + g'x subject to lb <= A x <= ub, with H (n x n) symmetric positive
/// definite, A (m x n). Bounds may be -inf/+inf; rows with lb == ub are equalities. The solver
/// reads the lower triangle of H only.
struct QpProblem {
  Eigen::Ref<const Eigen::MatrixXd> h;
  Eigen::Ref<const Eigen::VectorXd> g;
  Eigen::Ref<const Eigen::MatrixXd> a;
  Eigen::Ref<const Eigen::VectorXd> lb;
  Eigen::Ref<const Eigen::VectorXd> ub;
};

struct QpSettings {
  /// Cap on active-set changes (each constraint added or dropped is one iteration).
  int max_iterations = 1000;
  /// A row counts as violated when its violation divided by |a_i| exceeds this (units of x).
  double feasibility_tol = 1e-9;
};

/// The outcome of a solve. x and multipliers view the solver's storage: valid until the next
/// solve. multipliers holds one value per row such that H x + g = A' multipliers at the optimum:
/// positive at an active lower bound, negative at an active upper bound, zero when inactive.
struct QpResult {
  QpStatus status = QpStatus::kInvalidInput;
  int iterations = 0;
  int active_set_size = 0;
  Eigen::Map<const Eigen::VectorXd> x{nullptr, 0};
  Eigen::Map<const Eigen::VectorXd> multipliers{nullptr, 0};
};

/// Start of a solve.
enum class QpStart {
  kCold,  ///< from the unconstrained minimiser
  kWarm,  ///< from the previous solve's active set when n and m are unchanged, else cold
};

/// Goldfarb and Idnani's dual active-set method (Math. Programming 27, 1983): start at the
/// unconstrained minimiser, add the most violated row, drop rows whose multiplier would turn
/// negative, until no row is violated. H = L L' is factorised once per solve; the active set is
/// kept as J = L^-T Q and the triangular R of the QR factorisation of L^-1 N (N the active
/// normals), updated by a Householder reflection per added row and Givens rotations per dropped
/// row. J is formed only when a first row is added, so a solve whose unconstrained minimiser is
/// feasible costs one Cholesky factorisation. A warm start adds a guessed active set by QR updates
/// alone, solves for x and the multipliers on it, drops rows with negative multipliers, and then
/// iterates as usual, so any guess is safe: rows already satisfied and linearly dependent ones
/// cost nothing.
///
/// Memory: every workspace is sized for max_variables x max_constraints at construction or by
/// reserve(). A solve within that size allocates nothing on the heap; a larger problem grows the
/// workspaces once (and allocates then). solve() never throws; errors are statuses.
class QpSolver final {
 public:
  QpSolver(int max_variables, int max_constraints, const QpSettings& settings = {});

  QpSolver(const QpSolver&) = delete;
  QpSolver& operator=(const QpSolver&) = delete;
  QpSolver(QpSolver&&) = delete;
  QpSolver& operator=(QpSolver&&) = delete;

  /// Grows the workspaces to hold n variables and m rows (never shrinks).
  void reserve(int max_variables, int max_constraints);

  /// Solves `problem`, cold or from the previous active set.
  const QpResult& solve(const QpProblem& problem, QpStart start = QpStart::kCold);

  /// Solves `problem` starting from a guessed active set (rows out of range, bounds that are
  /// infinite and duplicates are ignored).
  const QpResult& solve(const QpProblem& problem, std::span<const QpActiveConstraint> guess);

  /// The active set at the end of the last solve (equalities first).
  std::span<const QpActiveConstraint> active_set() const;

  const QpResult& result() const { return result_; }
  const QpSettings& settings() const { return settings_; }

 private:
  QpStatus run(const QpProblem& problem, int guess_size);
  QpStatus factorize(const QpProblem& problem);
  void prepare_updates(const QpProblem& problem);
  QpStatus check_input(const QpProblem& problem) const;
  // normal and right-hand side of a constraint as n'x >= b (for kEquality: n'x = b)
  void analyze_rows(const QpProblem& problem);
  void compute_ax(const QpProblem& problem);
  void compute_d(int row);
  double load_normal(const QpProblem& problem, const QpActiveConstraint& c);
  bool add_by_qr(const QpActiveConstraint& c, double rhs, double multiplier);
  void drop(int k);
  void solve_on_active_set(const QpProblem& problem);
  const QpResult& finish(QpStatus status);

  QpSettings settings_;
  int n_ = 0;  // variables of the current problem
  int m_ = 0;  // rows of the current problem
  int q_ = 0;  // active constraints
  int iterations_ = 0;
  int capacity_n_ = 0;
  int capacity_m_ = 0;
  int previous_n_ = -1;  // size of the last problem solved to optimality (for kWarm)
  int previous_m_ = -1;

  Eigen::MatrixXd chol_;       // L in the lower triangle
  Eigen::MatrixXd j_;          // J = L^-T Q
  Eigen::MatrixXd scratch_;    // for forming L^-1
  bool j_ready_ = false;       // J and the row pattern are formed
  Eigen::MatrixXd r_;          // R, upper triangular, q x q used
  Eigen::VectorXd x_;          // primal iterate
  Eigen::VectorXd u_;          // multipliers of the active set
  Eigen::VectorXd rhs_;        // right-hand sides of the active set
  Eigen::VectorXd np_;         // normal of the constraint being added
  Eigen::VectorXd d_;          // J' np
  Eigen::VectorXd z_;          // primal step direction
  Eigen::VectorXd dual_;       // dual step direction R^-1 d1
  Eigen::VectorXd reflector_;  // essential part of a Householder vector
  Eigen::VectorXd work_;       // for applying it
  Eigen::VectorXd ax_;         // A x
  Eigen::VectorXd row_norm_;
  Eigen::VectorXd y_;  // multipliers per row
  std::vector<uint8_t> row_active_;
  std::vector<int> row_nonzeros_;  // per row
  std::vector<int> nonzero_cols_;  // row i's nonzero columns start at i * n
  bool sparse_rows_ = false;
  std::vector<QpActiveConstraint> active_;
  std::vector<QpActiveConstraint> guess_;
  QpResult result_;
};

/// A name for logs: "optimal", "infeasible", ...
const char* to_string(QpStatus status);

}  // namespace quadnav::controller
