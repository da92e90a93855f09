// Compiled engine of pinfivebar, on Pinocchio's header-only C++ templates.
//
// The Python package builds a Pinocchio model of the robot's tree; this module rebuilds the
// same tree in C++ from the numbers of that model (joint kinds and axes, placements,
// inertias, armature, gravity and, for a closed robot, the two closure frames) and runs,
// with no Python in between:
//   - motor-coordinate terms at a "current configuration" q, set by close() (Newton on the
//     passive angles from a full starting guess made in Python) or set_configuration():
//     S = d q_tree / d q_motor, H = S^T M S (crba), bias = S^T rnea(q, S v, S_dot v),
//     a = H^-1 (tau - bias), the endpoint Jacobian J = J_a S and J_dot;
//   - fixed-step RK4 (or explicit / semi-implicit Euler) on the constrained dynamics in tree
//     coordinates, with a torque held or an affine state-feedback law sampled every few steps,
//     recording the states and the closure frames' positions, watching the speed and
//     projecting the state back onto the loop when it drifts. Each stage solves the loop's KKT system exactly by its Schur complement:
//     M a + b = tau + J_c^T lambda, J_c a = -J_c_dot v, with M from crba, b from rnea and
//     the planar closure Jacobian J_c (2 rows). It is the system pinocchio::constraintDynamics
//     solves (the Python backend's reference calls it), without its generality (contact
//     Cholesky, proximal iterations), which costs ~30 s of compiling and ~25 % of run time.
// A serial robot (no set_closure) goes through the same code: every joint is a motor, S is
// the identity (in the order of motor_idx) and a stage is a = M^-1 (tau - b).
// Units are SI: rad or m, rad/s or m/s, N m or N, kg, kg m^2, s. Every tolerance and
// iteration count comes from Settings (made in Python); the one constant is the "exactly
// singular" guard of the projection (the smallest positive double).
//
// Build cost. Pinocchio instantiates every algorithm visitor for every joint type of the
// joint collection: the one below holds the 8 types the engine rebuilds, not the default 25.
// Even so Pinocchio's headers alone take ~0.7 GB of compiler memory, so setup.py compiles
// this file in parts (-DPINFIVEBAR_PART=k, in parallel) and links them: part 1 is the
// pybind11 module and sees no Pinocchio header; parts 2-4 are the engine (construction,
// kinematic terms with crba, dynamic terms with rnea and the stepping) and see no pybind11
// header. Without
// PINFIVEBAR_PART the file is one translation unit.

#ifndef PINFIVEBAR_PART
  #define PINFIVEBAR_PART 0
#endif
#define IN_PART(k) (PINFIVEBAR_PART == 0 || PINFIVEBAR_PART == (k))

#include <algorithm>
#include <cmath>
#include <iterator>
#include <limits>
#include <memory>
#include <mutex>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>

// ============================================================================ all parts
using RowMatrix = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

// The engine's codes, exported by the module as dicts (STATUS, LAWS, INTEGRATORS: name -> code)
// from the tables below; Python keeps the same tables (pinfivebar.backends.protocol: Status, LAWS,
// INTEGRATORS) so that it runs without the engine, and a test checks them against these.
struct Code {
  const char * name;
  int code;
};

// Integration outcome codes: SPEED, |v_tree|^2 reached max_speed2; NON_FINITE, the state is NaN
// or infinite; PROJECTION, the state could not be projected back onto the loop; CONTROLLER, a
// model-based law met a singularity at a tick.
enum Status : int { OK = 0, SPEED = 1, NON_FINITE = 2, PROJECTION = 3, CONTROLLER = 4 };
constexpr Code STATUS_CODES[] = {{"OK", OK}, {"SPEED", SPEED}, {"NON_FINITE", NON_FINITE},
                                 {"PROJECTION", PROJECTION}, {"CONTROLLER", CONTROLLER}};

// Model-based control laws the engine evaluates at each control tick, in motor coordinates
// (q, v the motor angles and speeds, H, b, J, J_dot the motor terms at the tick's state,
// pd = pd_off[i] - kp q - kd v, ref[i] a row of the reference):
//   GRAVITY_PD        tau = pd + b(q, 0)
//   FEEDFORWARD_TASK  tau = H J^-1 (ref[i] - J_dot v) + b(q, v) + pd   (ref: endpoint accelerations)
//   FEEDFORWARD_JOINT tau = H ref[i] + b(q, v) + pd                    (ref: motor accelerations)
//   COMPUTED_TORQUE   tau = H (ref[i] + pd) + b(q, v)                  (ref: motor accelerations)
//   PD                tau = pd                                         (ref: unused, may be empty)
// The terms come from the first RK4 stage of the tick's step (the same state): its crba pass
// gives M, S and J; one more rnea pass at the motor speeds gives b and J_dot v. A task-space
// feedforward with |det J| < jacobian_tolerance or det J = 0 is at a type 1 singularity
// (SingularFailure: the run stops with CONTROLLER). pinfivebar.backends.laws.law_torque is
// the Python definition of the same laws.
enum LawKind : int { GRAVITY_PD = 1, FEEDFORWARD_TASK = 2, FEEDFORWARD_JOINT = 3, COMPUTED_TORQUE = 4, PD = 5 };
constexpr Code LAW_CODES[] = {{"gravity-pd", GRAVITY_PD}, {"feedforward-task", FEEDFORWARD_TASK},
                              {"feedforward-joint", FEEDFORWARD_JOINT}, {"computed-torque", COMPUTED_TORQUE},
                              {"pd", PD}};

// Fixed-step integrators (module attributes of the same names): RK4, classical fourth order;
// EULER, explicit y += h f(y); SEMI_IMPLICIT_EULER, v += h a(q, v) then q += h v (symplectic).
enum Method : int { RK4 = 0, EULER = 1, SEMI_IMPLICIT_EULER = 2 };
constexpr Code METHOD_CODES[] = {{"rk4", RK4}, {"euler", EULER}, {"semi-implicit-euler", SEMI_IMPLICIT_EULER}};

// Coulomb friction (coulomb_step; the constants of pinfivebar.backends.coulomb): relative size of a
// singular value of the stuck joints' rows, and of a QR pivot of the free multipliers' columns,
// counted as zero (RANK_TOLERANCE); relative round-off of a joint speed below which its sign does
// not count as a violation (KKT_TOLERANCE); relative distance of a score to the largest that
// is a tie (TIE_TOLERANCE); outer iterations BASE + PER_JOINT k (MAX_ITERATIONS_*).
constexpr double COULOMB_RANK_TOLERANCE = 1e-12;
constexpr double COULOMB_KKT_TOLERANCE = 1e-12;
constexpr double COULOMB_TIE_TOLERANCE = 1e-9;
constexpr int COULOMB_MAX_ITERATIONS_BASE = 20, COULOMB_MAX_ITERATIONS_PER_JOINT = 10;

// Failures carrying one number, raised in Python as <Type>(message, value).
struct ValuedFailure : std::runtime_error {
  double value;
  ValuedFailure(const std::string & message, double v) : std::runtime_error(message), value(v) {}
};
struct ClosureFailure : ValuedFailure { using ValuedFailure::ValuedFailure; };   // |p_a - p_b| [m]
struct SingularFailure : ValuedFailure { using ValuedFailure::ValuedFailure; };  // det J_p or det H

// Bad shapes and values -> ValueError, bad indices -> IndexError.
inline void require(bool ok, const std::string & what) { if (!ok) throw std::invalid_argument(what); }
inline void require_index(bool ok, const std::string & what) { if (!ok) throw std::out_of_range(what); }

// Numerical policy, all from Python (pinfivebar.model.settings.Settings.engine_values()).
struct Settings {
  double closure_tolerance;       // close(): Newton stops at |p_a - p_b| <= this [m]
  int closure_max_iterations;     // close(): residual evaluations before ClosureFailure
  double projection_threshold;    // stepping: project when |p_a - p_b| > this [m] (inf: never)
  double projection_tolerance;    // projection: Newton stops at |p_a - p_b| <= this [m]
  int projection_max_iterations;  // projection: residual evaluations before PROJECTION

  // Tolerances positive and finite (projection_threshold may be inf), iterations >= 1.
  void validate() const {
    const std::pair<double, const char *> tolerances[] = {
      {closure_tolerance, "closure_tolerance"}, {projection_tolerance, "projection_tolerance"}};
    for (const auto & t : tolerances)
      require(t.first > 0.0 && std::isfinite(t.first), std::string(t.second) + " must be positive");
    require(projection_threshold > 0.0, "projection_threshold must be positive");
    require(closure_max_iterations >= 1 && projection_max_iterations >= 1, "iteration counts must be >= 1");
  }
};

// One integration run over steps start .. stop - 1 on the caller's row-major float64 arrays:
// states (rows x cols = 2 nv) of (q, v), tips (tip_rows x 6: the closure frames' origins at
// each sample a step starts from, and at the last row when the run reaches it). law == false: the tree torque
// tau (nv) is held; law == true: tau = clamp(offsets[i] - gain y_i, -lim, lim) is set at every
// step i with (i - start) % every == 0 (offsets: off_rows x nv, gain: nv x 2 nv, lim: nv).
struct Run {
  double *states = nullptr, *tips = nullptr;
  long long rows = 0, cols = 0, tip_rows = 0, tip_cols = 0, start = 0, stop = 0;
  double h = 0.0, max_speed2 = 0.0;  // step [s], bound on |v_tree|^2
  int method = RK4;
  bool law = false;
  const double *tau = nullptr, *offsets = nullptr, *gain = nullptr, *lim = nullptr;
  long long off_rows = 0, off_cols = 0, gain_rows = 0, gain_cols = 0;
  int every = 1;
  // Model-based law (kind != 0, see LawKind): pd_off (off_rows x n_motors), ref (ref_rows x
  // ref_cols), kp, kd (n_motors), lim (nv, tree order); the commanded motor torques of each
  // tick (before clipping) are written to commands (cmd_rows x n_motors).
  int kind = 0;
  int delay = 0;  // model-based law: ticks between sampling the state and applying its torque
                  // (zero torque until the first delayed command arrives)
  double jacobian_tolerance = 0.0;  // task-space feedforward: |det J| [m^2] of a type 1 singularity
  bool friction = false;  // feedforward and computed torque: add S^T (damping v + coulomb sign v)
  const double *pd_off = nullptr, *ref = nullptr, *kp = nullptr, *kd = nullptr;
  long long ref_rows = 0, ref_cols = 0, cmd_rows = 0, cmd_cols = 0;
  double *commands = nullptr;
};

// Joint speed [rad/s] up to which a law's Coulomb compensation counts a joint as at rest
// (pinfivebar.model.motors.COULOMB_DEADBAND; exported as _engine.COULOMB_DEADBAND).
constexpr double COULOMB_DEADBAND = 1e-9;

// Motor-coordinate dynamics at the current configuration (jac, jac_dot unset if serial).
struct MotorDynamics {
  Eigen::MatrixXd h;
  Eigen::VectorXd bias;
  Eigen::MatrixXd jac, jac_dot;
  bool closed;
};

// The terms of the motor-space inverse dynamics along a path q(s) (path_terms): per row,
// the closed tree configuration, a = H q', b = H q'' + C(q, q') q', c = g(q) [N m] and S
// (nv x n, row-major in nv * n columns).
struct PathTerms {
  RowMatrix trees, a, b, c, s;
};

// The speeds after a step with Coulomb friction (part 2; bound in part 1 as coulomb_step):
// speeds v+ minimising 1/2 (v - v_free)^T H (v - v_free) + h sum_j c_j |r_j v| (motor
// coordinates), the friction impulses mu [N m s] (H (v+ - v_free) + R^T mu = 0, |mu_j| <= h c_j),
// the stuck joints and the least-squares solves made. See coulomb_step in part 2.
struct CoulombStep {
  Eigen::VectorXd speeds, multipliers;
  std::vector<bool> stuck;
  int solves = 0;
};
CoulombStep coulomb_step(const Eigen::MatrixXd & mass, const Eigen::VectorXd & vfree, const Eigen::MatrixXd & rows,
                         const Eigen::VectorXd & friction, double h);

struct State;  // Pinocchio model, datas and caches (engine parts only)

// The robot's tree rebuilt in C++: methods defined in parts 2-4, bound in part 1.
class Engine {
public:
  // Part 2: construction.
  Engine(const std::vector<int> & parents, const std::vector<int> & kinds, const RowMatrix & axes,
         const std::vector<Eigen::Matrix4d> & placements, const std::vector<double> & masses,
         const RowMatrix & levers, const std::vector<Eigen::Matrix3d> & inertias,
         const Eigen::VectorXd & armature, const Eigen::Vector3d & gravity,
         const std::vector<int> & motor_idx, const Settings & settings);
  ~Engine();
  // Friction of the tree's joints, tree order: viscous [N m s/rad] and Coulomb [N m] (>= 0).
  void set_friction(const Eigen::VectorXd & damping, const Eigen::VectorXd & coulomb);
  void set_closure(int joint_a, const Eigen::Matrix4d & placement_a, int joint_b,
                   const Eigen::Matrix4d & placement_b, const std::vector<int> & passive_idx,
                   double det_tolerance);
  int nv() const;
  int n_motors() const;
  // Part 3: configuration and kinematic terms.
  void close(const Eigen::VectorXd & guess);
  void set_configuration(const Eigen::VectorXd & q_full);
  Eigen::VectorXd configuration() const;
  Eigen::MatrixXd null_space();
  Eigen::MatrixXd mass_matrix();
  Eigen::MatrixXd tree_mass_matrix(const Eigen::VectorXd & q);
  // Part 4: dynamic terms.
  Eigen::VectorXd bias_forces(const Eigen::VectorXd & v);
  Eigen::VectorXd forward_dynamics(const Eigen::VectorXd & v, const Eigen::VectorXd & tau);
  Eigen::VectorXd inverse_dynamics(const Eigen::VectorXd & v, const Eigen::VectorXd & a);
  MotorDynamics motor_dynamics(const Eigen::VectorXd & v);
  // tau = a(s) s_ddot + b(s) s_dot^2 + c(s) along a path (toppra's form), row by row.
  PathTerms path_terms(const Eigen::VectorXd & guess, const RowMatrix & q, const RowMatrix & dq,
                       const RowMatrix & ddq);
  Eigen::VectorXd tree_rnea(const Eigen::VectorXd & q, const Eigen::VectorXd & v, const Eigen::VectorXd & a);
  // Part 4: stepping.
  Eigen::VectorXd constraint_dynamics(const Eigen::VectorXd & q, const Eigen::VectorXd & v,
                                      const Eigen::VectorXd & tau);
  void check(const Run & run) const;         // shapes (invalid_argument) and indices (out_of_range)
  std::pair<int, int> run(const Run & run);  // (status, number of valid samples); no Python
  void model_law(const Run & run, int i, const Eigen::VectorXd & y);

private:
  std::unique_ptr<State> s_;
  std::mutex busy_;  // stepping runs without the GIL: one user of State::cdata at a time
};

// ============================================================================ engine parts 2-4
#if PINFIVEBAR_PART != 1

// Pinocchio's ModelTpl::addJoint and DataTpl's constructor look for mimic joints with
// boost::get<JointModelMimicTpl<...>>: a static error (strict get) for a collection without
// mimic joints; relaxed get returns the null pointer it should. Before any Boost header.
  #define BOOST_VARIANT_USE_RELAXED_GET_BY_DEFAULT
  #include <Eigen/Cholesky>
  #include <Eigen/LU>
// The types of State, then each part's algorithms. Every algorithm header includes
// pinocchio/multibody.hpp itself (Pinocchio 4.1): there is no narrower include.
  #include <pinocchio/multibody.hpp>
  #if IN_PART(2)
    #include <Eigen/SVD>
  #endif
  #if IN_PART(3)
    #include <pinocchio/algorithm/crba.hpp>
  #endif
  #if IN_PART(4)
    #include <pinocchio/algorithm/cholesky.hpp>
  #endif
  #if IN_PART(3) || IN_PART(4)
    #include <pinocchio/algorithm/frames.hpp>
    #include <pinocchio/algorithm/jacobian.hpp>
  #endif
  #if IN_PART(4)
    #include <pinocchio/algorithm/rnea.hpp>
  #endif

namespace pin = pinocchio;

// The subset of pinocchio::JointCollectionDefaultTpl (joint-collection.hxx) the engine rebuilds:
// RX, RY, RZ, RevoluteUnaligned, PX, PY, PZ, PrismaticUnaligned (the algorithms use only the
// two variants; the named typedefs of the default collection serve its parsers).
template<typename S, int O>
struct JointCollectionEngineTpl {
  typedef S Scalar;
  static constexpr int Options = O;
  typedef boost::variant<pin::JointModelRevoluteTpl<S, O, 0>, pin::JointModelRevoluteTpl<S, O, 1>,
                         pin::JointModelRevoluteTpl<S, O, 2>, pin::JointModelRevoluteUnalignedTpl<S, O>,
                         pin::JointModelPrismaticTpl<S, O, 0>, pin::JointModelPrismaticTpl<S, O, 1>,
                         pin::JointModelPrismaticTpl<S, O, 2>, pin::JointModelPrismaticUnalignedTpl<S, O>>
    JointModelVariant;
  typedef boost::variant<pin::JointDataRevoluteTpl<S, O, 0>, pin::JointDataRevoluteTpl<S, O, 1>,
                         pin::JointDataRevoluteTpl<S, O, 2>, pin::JointDataRevoluteUnalignedTpl<S, O>,
                         pin::JointDataPrismaticTpl<S, O, 0>, pin::JointDataPrismaticTpl<S, O, 1>,
                         pin::JointDataPrismaticTpl<S, O, 2>, pin::JointDataPrismaticUnalignedTpl<S, O>>
    JointDataVariant;
};

using Model = pin::ModelTpl<double, 0, JointCollectionEngineTpl>;
using Data = pin::DataTpl<double, 0, JointCollectionEngineTpl>;
using Matrix6x = Eigen::Matrix<double, 6, Eigen::Dynamic>;
using Matrix2x = Eigen::Matrix<double, 2, Eigen::Dynamic>;
constexpr pin::ReferenceFrame LWA = pin::LOCAL_WORLD_ALIGNED;

struct State {
  Model model;
  Data data, cdata;  // data: motor terms (current configuration); cdata: tree terms, stepping
  Settings settings;
  int nv = 0;
  std::vector<int> motor_idx;
  // Closure (closed == false: serial robot); p0, p1: the passive joints' velocity indices.
  bool closed = false;
  int p0 = 0, p1 = 0;
  pin::JointIndex joint_a = 0, joint_b = 0;
  pin::FrameIndex frame_a = 0, frame_b = 0;
  pin::SE3 place_a = pin::SE3::Identity(), place_b = pin::SE3::Identity();
  double det_tolerance = 0.0;
  // Current configuration and its cached terms (invalidated by close / set_configuration).
  bool have_q = false, have_jc = false, have_m = false, have_s = false, have_h = false;
  Eigen::VectorXd q, zero, vtree, t;
  Eigen::MatrixXd m, s, h;
  Eigen::LLT<Eigen::MatrixXd> llt;
  Matrix6x ja, jb, dja, djb;  // closure frames' Jacobians (LOCAL_WORLD_ALIGNED), their dJ
  Matrix2x jc;                // planar closure Jacobian: top two rows of ja - jb
  Eigen::Matrix2d jp_inv = Eigen::Matrix2d::Zero();
  Eigen::Matrix2d stage_jp_inv = Eigen::Matrix2d::Zero();  // J_p^-1 of a law's stage (not the cache's)
  // Stepping work: stages (q, v, a), stage inputs, held torque, projection terms; the tree
  // terms of a stage: M (upper triangle in cdata.M, factorised in place by Pinocchio's
  // sparse cholesky::decompose; tm: both triangles, made on demand), the bias b, the closure
  // frames' origins, the in-plane rows of their Jacobians (pja2, pjb2; pjc = pja2 - pjb2,
  // the planar closure Jacobian) and the closure's velocity product J_c_dot v. cols_a,
  // cols_b: the velocity indices of the joints that move closure frame a, b.
  Eigen::VectorXd stage[4], qs, vs, tau, qw;
  Matrix6x pja, pjb;
  Matrix2x pjc, pja2, pjb2;
  std::vector<int> cols_a, cols_b;
  Eigen::MatrixXd tm, rhs3, sm, lh;
  Eigen::VectorXd tb, free_a, mb, lq, lv, lpd, ltau, lf;  // lq ... lf, lh: a law's work
  // A delayed law: the tree torques of the last `delay` ticks (ring[t % delay] is tick t's)
  // and the ticks so far; before the first delayed command arrives the motors give zero.
  std::vector<Eigen::VectorXd> ring;
  long long ticks = 0;
  Eigen::Vector2d jdv = Eigen::Vector2d::Zero();
  Eigen::Vector3d tip_a = Eigen::Vector3d::Zero(), tip_b = Eigen::Vector3d::Zero();
  Eigen::Vector2d jdot_v = Eigen::Vector2d::Zero();
  // Friction (set_friction): the viscous torque -damping v at every stage; the Coulomb torques
  // of the joints coulomb_idx, by maximal dissipation once per step (coulomb_torque), into fric
  // (tree order) and held over the step (see pinfivebar.model.motors).
  Eigen::VectorXd damping, fric;
  bool damped = false;
  std::vector<int> coulomb_idx;
  std::vector<double> coulomb;

  explicit State(const Settings & st) : settings(st) {}
  int n_motors() const { return static_cast<int>(motor_idx.size()); }
  void forget() { have_jc = have_m = have_s = have_h = false; }
  void require_configuration() const {
    if (!have_q) throw std::logic_error("no current configuration: call close() or set_configuration()");
  }
  Eigen::Matrix2d passive_block(const Matrix2x & j) const {
    Eigen::Matrix2d jp;
    jp << j(0, p0), j(0, p1), j(1, p0), j(1, p1);
    return jp;
  }
  // q_p -= J_p^-1 r[:2] (the 2 x 2 inverse written out).
  void newton_update(const Eigen::Matrix2d & jp, double det, const Eigen::Vector3d & r, Eigen::VectorXd & qv) const {
    qv[p0] -= (jp(1, 1) * r[0] - jp(0, 1) * r[1]) / det;
    qv[p1] -= (jp(0, 0) * r[1] - jp(1, 0) * r[0]) / det;
  }
  // S = d q_tree / d q_motor from a planar closure Jacobian j into out (nv x n): ones at the
  // motors, passive rows -J_p^-1 J_a_m, with J_p^-1 into jinv; returns det J_p (part 3; the
  // caller judges a singularity).
  double speed_map(const Matrix2x & j, Eigen::MatrixXd & out, Eigen::Matrix2d & jinv) const;
  // Part 3 (crba, Jacobians), also used by parts 4 and 5.
  void compute_s();  // S and J_p^-1
  void compute_m();  // M, symmetrised
  void compute_h();  // H = S^T M S and its Cholesky factorisation
  bool project(Eigen::VectorXd & y);
  // Stage terms on cdata at (q, v): M and (closed) pja2, pjb2, pjc, tip_a, tip_b (part 3,
  // crba); then tb and (closed) jdot_v (part 4, rnea on the same pass's placements).
  void stage_mass(const Eigen::VectorXd & qv);
  void stage_bias(const Eigen::VectorXd & qv, const Eigen::VectorXd & vv);
  void symmetric_mass();  // tm = cdata.M with both triangles (part 3)
  // After stage_mass(qv) and with sm = S there: mb = S^T rnea(q, S vm, S_dot vm) and
  // (closed) jdv = J_dot vm of closure frame a (part 4, one rnea pass on cdata).
  void stage_motor_bias(const Eigen::VectorXd & qv, const Eigen::VectorXd & vm);
  // Part 3: fric from stage 0 (q, v, a) of a step h, after evaluate() left tm and pjc there.
  void coulomb_torque(const Eigen::VectorXd & stage0, double h);
  // Part 4 (rnea).
  Eigen::VectorXd bias(const Eigen::VectorXd & v);
};

template<typename Derived>
void require_finite(const Eigen::DenseBase<Derived> & x, const std::string & name) {
  require(x.allFinite(), name + " must be finite");
}

#endif

// ============================================================================ part 2: construction
#if IN_PART(2)

namespace {
  pin::SE3 se3(const Eigen::Matrix4d & h) {
    require_finite(h, "placements");
    return pin::SE3(Eigen::Matrix3d(h.topLeftCorner<3, 3>()), Eigen::Vector3d(h.topRightCorner<3, 1>()));
  }
}  // namespace

// kinds[j]: 0, 1, 2 revolute about x, y, z of the joint frame, 3 revolute about axes[j];
// 4, 5, 6 prismatic along x, y, z, 7 prismatic along axes[j]. parents[j] is the parent of
// joint j + 1 (0: the universe). Inertias: mass [kg], centre of mass in the joint frame
// (levers) [m], rotational inertia about the centre of mass [kg m^2]. Gravity [m/s^2].
Engine::Engine(const std::vector<int> & parents, const std::vector<int> & kinds, const RowMatrix & axes,
               const std::vector<Eigen::Matrix4d> & placements, const std::vector<double> & masses,
               const RowMatrix & levers, const std::vector<Eigen::Matrix3d> & inertias,
               const Eigen::VectorXd & armature, const Eigen::Vector3d & gravity,
               const std::vector<int> & motor_idx, const Settings & settings) {
  settings.validate();
  s_.reset(new State(settings));
  State & s = *s_;
  const std::size_t n = parents.size();
  require(n >= 1, "the tree needs at least one joint");
  require(kinds.size() == n && placements.size() == n && masses.size() == n && inertias.size() == n
            && static_cast<std::size_t>(axes.rows()) == n && static_cast<std::size_t>(levers.rows()) == n,
          "parents, kinds, axes, placements, masses, levers, inertias: different lengths");
  require(axes.cols() == 3 && levers.cols() == 3, "axes and levers must have shape (n, 3)");
  require_finite(axes, "axes"), require_finite(levers, "levers");
  for (std::size_t j = 0; j < n; ++j) {
    const std::string at = "[" + std::to_string(j) + "]";
    require_index(parents[j] >= 0 && static_cast<std::size_t>(parents[j]) <= j,
                  "parents" + at + " must be in [0, " + std::to_string(j) + "]");
    require(std::isfinite(masses[j]), "masses must be finite");
    require_finite(inertias[j], "inertias");
    const pin::SE3 placement = se3(placements[j]);
    const pin::JointIndex parent = static_cast<pin::JointIndex>(parents[j]);
    const std::string name = "joint_" + std::to_string(j + 1);
    Eigen::Vector3d axis = axes.row(j).transpose();
    if (kinds[j] == 3 || kinds[j] == 7) {
      require(axis.norm() > 0.0, "axes" + at + " must be nonzero");
      axis.normalize();
    }
    pin::JointIndex id = 0;
    switch (kinds[j]) {
      case 0: id = s.model.addJoint(parent, pin::JointModelRX(), placement, name); break;
      case 1: id = s.model.addJoint(parent, pin::JointModelRY(), placement, name); break;
      case 2: id = s.model.addJoint(parent, pin::JointModelRZ(), placement, name); break;
      case 3: id = s.model.addJoint(parent, pin::JointModelRevoluteUnaligned(axis), placement, name); break;
      case 4: id = s.model.addJoint(parent, pin::JointModelPX(), placement, name); break;
      case 5: id = s.model.addJoint(parent, pin::JointModelPY(), placement, name); break;
      case 6: id = s.model.addJoint(parent, pin::JointModelPZ(), placement, name); break;
      case 7: id = s.model.addJoint(parent, pin::JointModelPrismaticUnaligned(axis), placement, name); break;
      default: throw std::invalid_argument("kinds" + at + " = " + std::to_string(kinds[j]) + " is not in 0..7");
    }
    s.model.appendBodyToJoint(id, pin::Inertia(masses[j], Eigen::Vector3d(levers.row(j).transpose()), inertias[j]));
  }
  s.nv = static_cast<int>(s.model.nv);
  require(armature.size() == s.nv, "armature must have shape (nv,)");
  require_finite(armature, "armature"), require_finite(gravity, "gravity");
  s.model.armature = armature;
  s.model.gravity.linear(gravity);
  std::vector<bool> seen(static_cast<std::size_t>(s.nv), false);
  for (const int k : motor_idx) {
    require_index(k >= 0 && k < s.nv, "motor_idx entries must be in [0, nv)");
    require(!seen[static_cast<std::size_t>(k)], "motor_idx entries must be distinct");
    seen[static_cast<std::size_t>(k)] = true;
  }
  s.motor_idx = motor_idx;
  s.data = Data(s.model), s.cdata = Data(s.model);
  s.zero = Eigen::VectorXd::Zero(s.nv);
  for (auto & stage : s.stage) stage.setZero(3 * s.nv);
  s.tm.setZero(s.nv, s.nv), s.rhs3.setZero(s.nv, 3), s.sm.setZero(s.nv, s.n_motors());
  s.tb.setZero(s.nv), s.free_a.setZero(s.nv), s.mb.setZero(s.n_motors());
  s.damping.setZero(s.nv), s.fric.setZero(s.nv);
}

Engine::~Engine() = default;
int Engine::nv() const { return s_->nv; }
int Engine::n_motors() const { return s_->n_motors(); }

// The origins of two frames, given by their parent joint ids and placements, coincide: a planar
// loop (x, y) closed by two passive joints. |det J_p| < det_tolerance [m^2/rad^2 for revolute
// passive joints] is a parallel singularity. A second call replaces the closure.
void Engine::set_friction(const Eigen::VectorXd & damping, const Eigen::VectorXd & coulomb) {
  State & s = *s_;
  require(damping.size() == s.nv && coulomb.size() == s.nv, "damping and coulomb must have shape (nv,)");
  require(damping.allFinite() && coulomb.allFinite() && (damping.array() >= 0.0).all() && (coulomb.array() >= 0.0).all(),
          "damping and coulomb must be finite and >= 0");
  std::lock_guard<std::mutex> lock(busy_);
  s.damping = damping, s.damped = (damping.array() != 0.0).any();
  s.coulomb_idx.clear(), s.coulomb.clear();
  for (int j = 0; j < s.nv; ++j)
    if (coulomb[j] != 0.0) s.coulomb_idx.push_back(j), s.coulomb.push_back(coulomb[j]);
  s.fric.setZero(s.nv);
}

void Engine::set_closure(int joint_a, const Eigen::Matrix4d & placement_a, int joint_b,
                         const Eigen::Matrix4d & placement_b, const std::vector<int> & passive_idx,
                         double det_tolerance) {
  State & s = *s_;
  const int nj = static_cast<int>(s.model.njoints);
  require_index(joint_a >= 0 && joint_a < nj && joint_b >= 0 && joint_b < nj, "closure joints must be in [0, njoints)");
  require(joint_a != joint_b, "the closure frames must be on different joints");
  require(passive_idx.size() == 2 && s.nv == s.n_motors() + 2,
          "a closed robot needs exactly two passive joints (nv == n_motors + 2)");
  for (const int k : passive_idx) {
    require_index(k >= 0 && k < s.nv, "passive_idx entries must be in [0, nv)");
    for (const int m : s.motor_idx) require(k != m, "passive_idx and motor_idx must be disjoint");
  }
  require(passive_idx[0] != passive_idx[1], "passive_idx entries must be distinct");
  require(det_tolerance > 0.0 && std::isfinite(det_tolerance), "det_tolerance must be positive");
  const pin::SE3 pa = se3(placement_a), pb = se3(placement_b);
  std::lock_guard<std::mutex> lock(busy_);
  s.joint_a = static_cast<pin::JointIndex>(joint_a), s.joint_b = static_cast<pin::JointIndex>(joint_b);
  s.place_a = pa, s.place_b = pb;
  s.p0 = passive_idx[0], s.p1 = passive_idx[1];
  s.det_tolerance = det_tolerance;
  // The closure frames as model frames too, for getFrameJacobianTimeVariation.
  const pin::Frame fa("closure_a", s.joint_a, s.place_a, pin::OP_FRAME);
  const pin::Frame fb("closure_b", s.joint_b, s.place_b, pin::OP_FRAME);
  if (!s.closed) s.frame_a = s.model.addFrame(fa), s.frame_b = s.model.addFrame(fb);
  else s.model.frames[s.frame_a] = fa, s.model.frames[s.frame_b] = fb;
  for (auto * side : {&s.cols_a, &s.cols_b}) {
    side->clear();
    for (const pin::JointIndex j : s.model.supports[side == &s.cols_a ? s.joint_a : s.joint_b])
      if (j > 0) side->push_back(s.model.joints[j].idx_v());
  }
  s.data = Data(s.model), s.cdata = Data(s.model);
  s.closed = true, s.have_q = false;
  s.forget();
}

// (Part 2 holds it: Eigen's JacobiSVD in part 3 put that part over 1.5 GB of compiler memory;
// once per step, and only with Coulomb friction.)
//
// coulomb_step: the algorithm of pinfivebar.backends.coulomb (the Python backend's copy; its
// module docstring has the derivation), in the same order and with the same tolerances. The
// minimiser of F is found from the dual, a bounded-variable least squares: with H = L L^T,
// E = L^-1 R^T (n x k) and d = L^T v_free, min 1/2 |E mu - d|^2 over |mu_j| <= h c_j, whose
// gradient is -R v (L^T v = d - E mu). A multiplier at +h c_j means joint j slides forward, at
// -h c_j backward, strictly inside its box that it sticks. Active set (Lawson-Hanson NNLS,
// two-sided as in Stark-Parker BVLS): start with every joint sliding with the sign of r_j v_free
// (the face the free motion predicts); free the bound multiplier whose joint speed most violates
// its sign (largest violation / |E_j|, the first within TIE_TOLERANCE of it) beyond
// KKT_TOLERANCE; solve the least squares over the free multipliers (modified Gram-Schmidt QR);
// step back to the first bound a free value crosses and solve again; a freed column dependent
// on the free ones (QR pivot), a free set already n wide, or a solve pushing it further out
// puts it back, blocked until mu next changes.
// Stop when no bound multiplier violates its sign. The free columns stay independent (at most n
// free: dependent rows, e.g. k > n joints stuck at rest, are the ordinary case). The speeds are
// then the candidate of the face found (the stuck rows' null space from their SVD, exactly 0
// when they have rank n). Cost: each outer iteration lowers the dual objective strictly (finite,
// no active set twice; worst case the active sets with independent free columns,
// sum_{i <= n} C(k, i) 2^(k - i), e.g. 33 024 for n = 3, k = 10 against 3^10 = 59 049 face
// solves before); in practice about one solve per joint that changes state. The iteration cap
// only guards against a round-off cycle (then the last face's candidate).
namespace {
  // The small factorisations of coulomb_step, written out (pinfivebar.backends.coulomb's
  // _cholesky and _least_squares): Eigen's LLT and HouseholderQR cost part 2 ~0.2 GB more of
  // compiler memory. Lower Cholesky factor of a symmetric positive definite matrix.
  Eigen::MatrixXd cholesky_lower(const Eigen::MatrixXd & a) {
    const Eigen::Index n = a.rows();
    Eigen::MatrixXd l = Eigen::MatrixXd::Zero(n, n);
    for (Eigen::Index j = 0; j < n; ++j) {
      double diagonal = a(j, j);
      for (Eigen::Index p = 0; p < j; ++p) diagonal -= l(j, p) * l(j, p);
      l(j, j) = std::sqrt(diagonal);
      for (Eigen::Index i = j + 1; i < n; ++i) {
        double x = a(i, j);
        for (Eigen::Index p = 0; p < j; ++p) x -= l(i, p) * l(j, p);
        l(i, j) = x / l(j, j);
      }
    }
    return l;
  }

  // L^-1 b, column by column (forward substitution).
  Eigen::MatrixXd forward_solve(const Eigen::MatrixXd & l, const Eigen::MatrixXd & b) {
    Eigen::MatrixXd x = b;
    for (Eigen::Index c = 0; c < b.cols(); ++c)
      for (Eigen::Index i = 0; i < l.rows(); ++i) {
        for (Eigen::Index p = 0; p < i; ++p) x(i, c) -= l(i, p) * x(p, c);
        x(i, c) /= l(i, i);
      }
    return x;
  }

  // z minimising |a z - b| by modified Gram-Schmidt (a = Q R, R z = Q^T b); false, z unset, if a
  // pivot |R_jj| is at most RANK_TOLERANCE times the largest column norm of a (dependent columns).
  bool least_squares(const Eigen::MatrixXd & a, const Eigen::VectorXd & b, Eigen::VectorXd & z) {
    const Eigen::Index m = a.cols();
    Eigen::MatrixXd q = a, r = Eigen::MatrixXd::Zero(m, m);
    const double largest = m > 0 ? a.colwise().norm().maxCoeff() : 0.0;
    for (Eigen::Index j = 0; j < m; ++j) {
      for (Eigen::Index i = 0; i < j; ++i) {
        r(i, j) = q.col(i).dot(q.col(j));
        q.col(j) -= r(i, j) * q.col(i);
      }
      r(j, j) = q.col(j).norm();
      if (!(r(j, j) > COULOMB_RANK_TOLERANCE * largest)) return false;
      q.col(j) /= r(j, j);
    }
    z = q.transpose() * b;
    for (Eigen::Index i = m - 1; i >= 0; --i) {
      for (Eigen::Index p = i + 1; p < m; ++p) z[i] -= r(i, p) * z[p];
      z[i] /= r(i, i);
    }
    return true;
  }
}  // namespace

CoulombStep coulomb_step(const Eigen::MatrixXd & mass, const Eigen::VectorXd & vfree, const Eigen::MatrixXd & rows,
                         const Eigen::VectorXd & friction, double h) {
  const int k = static_cast<int>(rows.rows()), n = static_cast<int>(rows.cols());
  const Eigen::VectorXd hc = h * friction;
  const Eigen::MatrixXd lower = cholesky_lower(mass);
  const Eigen::MatrixXd e = forward_solve(lower, rows.transpose());
  const Eigen::VectorXd d = lower.transpose() * vfree;
  const Eigen::VectorXd norms = e.colwise().norm().transpose();
  const Eigen::VectorXd tol = COULOMB_KKT_TOLERANCE * (d.norm() + norms.dot(hc)) * norms;
  // state: +1 at the upper bound (sliding forward), -1 at the lower, 0 free (stuck).
  const Eigen::VectorXd speeds_free = rows * vfree;
  Eigen::VectorXd state(k), mu(k);
  for (int j = 0; j < k; ++j) state[j] = speeds_free[j] >= 0.0 ? 1.0 : -1.0, mu[j] = state[j] * hc[j];
  std::vector<bool> blocked(static_cast<std::size_t>(k), false);
  CoulombStep out;
  const int iterations = COULOMB_MAX_ITERATIONS_BASE + COULOMB_MAX_ITERATIONS_PER_JOINT * k;
  std::vector<int> free, bound;
  for (int it = 0; it < iterations; ++it) {
    const Eigen::VectorXd w = e.transpose() * (d - e * mu);
    int t = -1, n_free = 0;
    const double none = -std::numeric_limits<double>::infinity();
    Eigen::VectorXd score = Eigen::VectorXd::Constant(k, none);
    for (int j = 0; j < k; ++j) {
      n_free += state[j] == 0.0;
      const double violation = -state[j] * w[j];
      if (state[j] != 0.0 && !blocked[static_cast<std::size_t>(j)] && violation > tol[j] && hc[j] > 0.0)
        score[j] = violation / (norms[j] > 0.0 ? norms[j] : 1.0);
    }
    const double best = score.maxCoeff();
    if (best == none || n_free >= n) break;
    while (!(score[++t] >= (1.0 - COULOMB_TIE_TOLERANCE) * best)) {}  // the first of the tie
    const double side = state[t];
    state[t] = 0.0;
    bool first = true;
    while (true) {
      free.clear(), bound.clear();
      for (int j = 0; j < k; ++j) (state[j] == 0.0 ? free : bound).push_back(j);
      const int m = static_cast<int>(free.size());
      Eigen::MatrixXd ef(n, m);
      Eigen::VectorXd target = d;
      for (int i = 0; i < m; ++i) ef.col(i) = e.col(free[static_cast<std::size_t>(i)]);
      for (const int j : bound) target -= e.col(j) * mu[j];
      Eigen::VectorXd z;
      ++out.solves;
      if (!least_squares(ef, target, z)) {  // dependent on the free columns (only t can be)
        if (first) state[t] = side, blocked[static_cast<std::size_t>(t)] = true;
        break;
      }
      if (first) {
        const int at = static_cast<int>(std::lower_bound(free.begin(), free.end(), t) - free.begin());
        if (side * (z[at] - mu[t]) >= 0.0) {
          state[t] = side, blocked[static_cast<std::size_t>(t)] = true;  // pushed further out: round-off
          break;
        }
      }
      first = false;
      double alpha = std::numeric_limits<double>::infinity();
      Eigen::VectorXd alphas = Eigen::VectorXd::Constant(m, alpha);
      bool any_outside = false;
      for (int i = 0; i < m; ++i) {
        const int j = free[static_cast<std::size_t>(i)];
        const double lo = -hc[j], hi = hc[j];
        if (z[i] <= lo || z[i] >= hi) {
          any_outside = true;
          alphas[i] = ((z[i] >= hi ? hi : lo) - mu[j]) / (z[i] - mu[j]);
          alpha = std::min(alpha, alphas[i]);
        }
      }
      std::fill(blocked.begin(), blocked.end(), false);
      if (!any_outside) {
        for (int i = 0; i < m; ++i) mu[free[static_cast<std::size_t>(i)]] = z[i];
        break;
      }
      for (int i = 0; i < m; ++i) {
        const int j = free[static_cast<std::size_t>(i)];
        const double lo = -hc[j], hi = hc[j];
        const bool outside = z[i] <= lo || z[i] >= hi;
        const double mf = mu[j] + alpha * (z[i] - mu[j]);
        const bool hit_hi = (outside && alphas[i] == alpha && z[i] >= hi) || mf >= hi;
        const bool hit_lo = !hit_hi && ((outside && alphas[i] == alpha && z[i] <= lo) || mf <= lo);
        mu[j] = hit_hi ? hi : (hit_lo ? lo : mf);
        if (hit_hi) state[j] = 1.0;
        if (hit_lo) state[j] = -1.0;
      }
    }
  }
  // The candidate of the face found: v = B (B^T H B)^-1 B^T (H v_free - g), B the stuck rows' null space.
  int n_stuck = 0;
  out.stuck.assign(static_cast<std::size_t>(k), false);
  for (int j = 0; j < k; ++j) n_stuck += (out.stuck[static_cast<std::size_t>(j)] = state[j] == 0.0);
  const Eigen::VectorXd g = rows.transpose() * hc.cwiseProduct(state);
  Eigen::MatrixXd basis = Eigen::MatrixXd::Identity(n, n);
  if (n_stuck > 0) {
    Eigen::MatrixXd a(n_stuck, n);
    for (int j = 0, r = 0; j < k; ++j)
      if (state[j] == 0.0) a.row(r++) = rows.row(j);
    const Eigen::JacobiSVD<Eigen::MatrixXd> svd(a, Eigen::ComputeFullV);
    const Eigen::VectorXd & sv = svd.singularValues();
    int rank = 0;
    for (int i = 0; i < sv.size(); ++i) rank += sv[i] > COULOMB_RANK_TOLERANCE * std::max(1.0, sv[0]);
    basis = svd.matrixV().rightCols(n - rank);
  }
  if (basis.cols() == 0) {
    out.speeds = Eigen::VectorXd::Zero(n);
  } else {
    const Eigen::MatrixXd reduced = basis.transpose() * mass * basis;
    out.speeds = basis * reduced.partialPivLu().solve(basis.transpose() * (mass * vfree - g));
  }
  out.multipliers = mu;
  return out;
}

// H (v_free - v+) / h on the motors, v_free = v + h a from stage 0 and v+ from coulomb_step; H and
// S from stage 0's tm and pjc.
void State::coulomb_torque(const Eigen::VectorXd & st, double h) {
  const int n = n_motors(), k = static_cast<int>(coulomb_idx.size());
  Eigen::MatrixXd sm;
  Eigen::Matrix2d jinv;
  speed_map(pjc, sm, jinv);
  symmetric_mass();
  const Eigen::MatrixXd hm = sm.transpose() * tm * sm;
  Eigen::VectorXd vfree(n);
  for (int c = 0; c < n; ++c) {
    const int j = motor_idx[static_cast<std::size_t>(c)];
    vfree[c] = st[nv + j] + h * st[2 * nv + j];
  }
  Eigen::MatrixXd rows(k, n);
  Eigen::VectorXd friction(k);
  for (int i = 0; i < k; ++i) rows.row(i) = sm.row(coulomb_idx[static_cast<std::size_t>(i)]), friction[i] = coulomb[static_cast<std::size_t>(i)];
  const Eigen::VectorXd f = hm * (vfree - coulomb_step(hm, vfree, rows, friction, h).speeds) / h;
  fric.setZero(nv);
  for (int c = 0; c < n; ++c) fric[motor_idx[static_cast<std::size_t>(c)]] = f[c];
}

#endif

// ============================================================================ part 3: kinematic terms
#if IN_PART(3)

namespace {
  const char * const SINGULAR = "parallel singularity: |det J_p| < det_tolerance";
  const char * const SERIAL_SINGULAR = "serial singularity: |det J| < jacobian_tolerance";

  // Closure residual p_a - p_b [m], the frames' Jacobians a, b and the planar closure Jacobian
  // j, after a pass that left d.oMi and d.J (computeJointJacobians or crba WORLD).
  Eigen::Vector3d closure_terms(const State & s, Data & d, Matrix6x & a, Matrix6x & b, Matrix2x & j) {
    a.setZero(6, s.nv), b.setZero(6, s.nv);
    pin::getFrameJacobian(s.model, d, s.joint_a, s.place_a, LWA, a);
    pin::getFrameJacobian(s.model, d, s.joint_b, s.place_b, LWA, b);
    j = a.topRows<2>() - b.topRows<2>();
    return d.oMi[s.joint_a].act(s.place_a.translation()) - d.oMi[s.joint_b].act(s.place_b.translation());
  }

  void store_mass_matrix(State & s) {
    s.m = s.data.M;
    s.m.triangularView<Eigen::StrictlyLower>() = s.m.transpose().triangularView<Eigen::StrictlyLower>();
    s.have_m = true;
  }

  // A serial robot's motors are all its joints (S is then a permutation of the identity).
  void check_configuration(const State & s, const Eigen::VectorXd & q, const char * name) {
    require(q.size() == s.nv, std::string(name) + " must have shape (nv,)");
    require_finite(q, name);
    require(s.closed || s.n_motors() == s.nv, "a serial robot needs every joint in motor_idx");
  }
}  // namespace

// S (nv x n): ones at (motor_idx[k], k); closed robot: passive rows -J_p^-1 J_a_m.
void State::compute_s() {
  require_configuration();
  if (have_s) return;
  if (closed && !have_jc) {
    pin::computeJointJacobians(model, data, q);
    closure_terms(*this, data, ja, jb, jc);
    have_jc = true;
  }
  const double det = speed_map(jc, s, jp_inv);
  if (closed && !(std::abs(det) >= det_tolerance)) throw SingularFailure(SINGULAR, det);
  have_s = true;
}

double State::speed_map(const Matrix2x & j, Eigen::MatrixXd & out, Eigen::Matrix2d & jinv) const {
  const int n = n_motors();
  out.setZero(nv, n);
  for (int k = 0; k < n; ++k) out(motor_idx[static_cast<std::size_t>(k)], k) = 1.0;
  if (!closed) return 1.0;
  const Eigen::Matrix2d jp = passive_block(j);
  const double det = jp.determinant();
  jinv << jp(1, 1) / det, -jp(0, 1) / det, -jp(1, 0) / det, jp(0, 0) / det;
  for (int k = 0; k < n; ++k) {
    const int m = motor_idx[static_cast<std::size_t>(k)];
    out(p0, k) = -(jinv(0, 0) * j(0, m) + jinv(0, 1) * j(1, m));
    out(p1, k) = -(jinv(1, 0) * j(0, m) + jinv(1, 1) * j(1, m));
  }
  return det;
}

void State::compute_m() {
  require_configuration();
  if (have_m) return;
  pin::crba(model, data, q, pin::Convention::WORLD);
  store_mass_matrix(*this);
}

void State::compute_h() {
  if (have_h) return;
  compute_s();
  compute_m();
  h.noalias() = s.transpose() * m * s;
  llt.compute(h);
  have_h = true;
}

namespace {
  // The x, y rows of the Jacobian of the world point p moved by the joints at velocity indices
  // cols, from the joints' world-frame Jacobian j (spatial velocities at the world origin:
  // the point moves at v + w x p), into out (2 x nv, the other columns zero). The rows
  // getFrameJacobian(..., LOCAL_WORLD_ALIGNED) gives, without its 6 x nv fill.
  void planar_rows(const Matrix6x & j, const std::vector<int> & cols, const Eigen::Vector3d & p, Matrix2x & out) {
    out.setZero();
    for (const int k : cols) {
      const auto c = j.col(k);
      out(0, k) = c[0] + (c[4] * p[2] - c[5] * p[1]);
      out(1, k) = c[1] + (c[5] * p[0] - c[3] * p[2]);
    }
  }
}  // namespace

// M(q) (upper triangle) on cdata (finish() factorises it); closed robot: the closure frames'
// origins and the planar closure Jacobian from the same pass (crba WORLD leaves oMi and J).
void State::stage_mass(const Eigen::VectorXd & qv) {
  pin::crba(model, cdata, qv, pin::Convention::WORLD);
  if (!closed) return;
  tip_a = cdata.oMi[joint_a].act(place_a.translation());
  tip_b = cdata.oMi[joint_b].act(place_b.translation());
  pja2.resize(2, nv), pjb2.resize(2, nv);
  planar_rows(cdata.J, cols_a, tip_a, pja2);
  planar_rows(cdata.J, cols_b, tip_b, pjb2);
  pjc = pja2 - pjb2;
}

void State::symmetric_mass() {
  tm = cdata.M;
  tm.triangularView<Eigen::StrictlyLower>() = tm.transpose().triangularView<Eigen::StrictlyLower>();
}

// Newton on the passive angles of y = (q, v) from the current ones (on cdata), then the passive
// speeds v_p = -J_p^-1 J_a_m v_m. Near a type 2 singularity (|det J_p| < det_tolerance), where the
// passive angles alone cannot close the loop, the minimum-norm step over every joint,
// J_c^T (J_c J_c^T)^-1 r, and the same correction of the speeds (J_c keeps its rank there), as the
// Python backend does. False on a non-finite residual, an exactly singular J_c J_c^T or no
// convergence in projection_max_iterations residual evaluations (y is then unchanged).
bool State::project(Eigen::VectorXd & y) {
  qw = y.head(nv);
  Eigen::Matrix2d jp;
  double det = 0.0;
  bool converged = false;
  const auto min_norm = [this](const Eigen::Vector2d & r, Eigen::VectorXd & out) {
    const double a = pjc.row(0).squaredNorm(), b = pjc.row(0).dot(pjc.row(1)), c = pjc.row(1).squaredNorm();
    const double d = a * c - b * b;
    if (!(std::abs(d) >= std::numeric_limits<double>::min())) return false;
    const Eigen::Vector2d w((c * r[0] - b * r[1]) / d, (a * r[1] - b * r[0]) / d);
    out = pjc.transpose() * w;
    return true;
  };
  Eigen::VectorXd step;
  for (int it = 0; it < settings.projection_max_iterations && !converged; ++it) {
    pin::computeJointJacobians(model, cdata, qw);
    const Eigen::Vector3d r = closure_terms(*this, cdata, pja, pjb, pjc);
    jp = passive_block(pjc);
    det = jp.determinant();
    if (!std::isfinite(r.norm())) return false;
    converged = r.norm() <= settings.projection_tolerance;
    if (converged) break;
    if (std::abs(det) >= det_tolerance) {
      newton_update(jp, det, r, qw);
    } else {
      if (!min_norm(r.head<2>(), step)) return false;
      qw -= step;
    }
  }
  if (!converged) return false;
  y.head(nv) = qw;
  if (std::abs(det) >= det_tolerance) {
    Eigen::Vector2d w = Eigen::Vector2d::Zero();  // J_a_m v_m
    for (const int k : motor_idx) w += pjc.col(k) * y[nv + k];
    y[nv + p0] = -(jp(1, 1) * w[0] - jp(0, 1) * w[1]) / det;
    y[nv + p1] = -(jp(0, 0) * w[1] - jp(1, 0) * w[0]) / det;
  } else {
    const Eigen::Vector2d jv = pjc * y.tail(nv);
    if (!min_norm(jv, step)) return false;
    y.tail(nv) -= step;
  }
  return true;
}

// Closed robot: Newton on the passive angles from the full guess (its motor entries are kept),
// up to closure_max_iterations residual evaluations. Serial robot: the guess is stored.
void Engine::close(const Eigen::VectorXd & guess) {
  State & s = *s_;
  check_configuration(s, guess, "guess");
  s.have_q = false;
  s.forget();
  if (!s.closed) {
    s.q = guess, s.have_q = true;
    return;
  }
  Eigen::VectorXd q = guess;
  double res = std::numeric_limits<double>::quiet_NaN();
  for (int it = 0; it < s.settings.closure_max_iterations; ++it) {
    // One crba pass (WORLD convention) also leaves the joint placements and Jacobians in data:
    // at the solution the mass matrix is known too.
    pin::crba(s.model, s.data, q, pin::Convention::WORLD);
    const Eigen::Vector3d r = closure_terms(s, s.data, s.ja, s.jb, s.jc);
    res = r.norm();
    if (res <= s.settings.closure_tolerance) {
      s.q = q, s.have_q = s.have_jc = true;
      store_mass_matrix(s);
      return;
    }
    if (!std::isfinite(res)) break;
    const Eigen::Matrix2d jp = s.passive_block(s.jc);
    const double det = jp.determinant();
    if (!(std::abs(det) >= s.det_tolerance)) throw SingularFailure(SINGULAR, det);
    s.newton_update(jp, det, r, q);
  }
  throw ClosureFailure("the closure Newton iterations did not converge", res);
}

// The current configuration as given (the simulator's state), no solve.
void Engine::set_configuration(const Eigen::VectorXd & q_full) {
  check_configuration(*s_, q_full, "q_full");
  s_->forget();
  s_->q = q_full, s_->have_q = true;
}

Eigen::VectorXd Engine::configuration() const { s_->require_configuration(); return s_->q; }
Eigen::MatrixXd Engine::null_space() { s_->compute_s(); return s_->s; }
Eigen::MatrixXd Engine::mass_matrix() { s_->compute_h(); return s_->h; }

// At a given tree configuration, for load-time checks and tests (the motor cache is untouched).
Eigen::MatrixXd Engine::tree_mass_matrix(const Eigen::VectorXd & q) {
  require(q.size() == s_->nv, "q must have shape (nv,)");
  std::lock_guard<std::mutex> lock(busy_);
  pin::crba(s_->model, s_->cdata, q, pin::Convention::WORLD);
  Eigen::MatrixXd m = s_->cdata.M;
  m.triangularView<Eigen::StrictlyLower>() = m.transpose().triangularView<Eigen::StrictlyLower>();
  return m;
}

// (Part 3 holds it to keep part 4, the largest, under ~1.45 GB of compiler memory.)
// The motor torques of a model-based law at sample i, state y (tree), into commands[i]; the
// tree torque s.tau (unclipped). Called after stage_mass(y.head(nv)) on cdata: M, J_c and the
// closure frame's J come from that pass (see LawKind). SingularFailure at a type 2 singularity.
void Engine::model_law(const Run & r, int i, const Eigen::VectorXd & y) {
  State & s = *s_;
  const int n = s.n_motors(), nv = s.nv;
  Eigen::VectorXd &qm = s.lq, &vm = s.lv, &pd = s.lpd, &tau_m = s.ltau;  // no allocation per tick
  qm.resize(n), vm.resize(n);
  for (int k = 0; k < n; ++k) {
    const int j = s.motor_idx[static_cast<std::size_t>(k)];
    qm[k] = y[j], vm[k] = y[nv + j];
  }
  const Eigen::Map<const Eigen::VectorXd> kp(r.kp, n), kd(r.kd, n);
  const Eigen::Map<const RowMatrix> pd_off(r.pd_off, r.off_rows, n), ref(r.ref, r.ref_rows, r.ref_cols);
  pd = pd_off.row(i).transpose() - kp.cwiseProduct(qm) - kd.cwiseProduct(vm);
  if (r.kind == PD) {
    tau_m = pd;
  } else {
    const double det = s.speed_map(s.pjc, s.sm, s.stage_jp_inv);  // S at y
    if (s.closed && !(std::abs(det) >= s.det_tolerance)) throw SingularFailure(SINGULAR, det);
    s.symmetric_mass();
    if (r.kind == GRAVITY_PD) {
      vm.setZero();
      s.stage_motor_bias(s.qs, vm);
      tau_m = pd + s.mb;
    } else {
      Eigen::MatrixXd & hm = s.lh;
      hm.noalias() = s.sm.transpose() * (s.tm * s.sm);
      s.stage_motor_bias(s.qs, vm);
      if (r.kind == FEEDFORWARD_TASK) {
        Eigen::Matrix2d jac;  // 2 x 2 (check(): two motors)
        jac.noalias() = s.pja2 * s.sm;
        const double det_j = jac.determinant();
        if (!(std::abs(det_j) >= r.jacobian_tolerance) || det_j == 0.0) throw SingularFailure(SERIAL_SINGULAR, det_j);
        const Eigen::Vector2d a_ff = jac.partialPivLu().solve(ref.row(i).transpose() - s.jdv);
        tau_m.noalias() = hm * a_ff;
        tau_m += s.mb + pd;
      } else if (r.kind == FEEDFORWARD_JOINT) {
        tau_m.noalias() = hm * ref.row(i).transpose();
        tau_m += s.mb + pd;
      } else {
        tau_m.noalias() = hm * (ref.row(i).transpose() + pd);
        tau_m += s.mb;
      }
      // The joints' friction at the measured speeds (stage_motor_bias left S vm in vtree), as
      // Robot.friction_torque: viscous damping v_tree, Coulomb c sign(v_tree) (0 at rest).
      if (r.friction && (s.damped || !s.coulomb_idx.empty())) {
        Eigen::VectorXd & f = s.lf;
        if (s.damped) f = s.damping.cwiseProduct(s.vtree);
        else f.setZero(nv);
        for (std::size_t c = 0; c < s.coulomb_idx.size(); ++c) {
          const double w = s.vtree[s.coulomb_idx[c]];
          if (std::abs(w) > COULOMB_DEADBAND) f[s.coulomb_idx[c]] += s.coulomb[c] * (w > 0.0 ? 1.0 : -1.0);
        }
        tau_m.noalias() += s.sm.transpose() * f;
      }
    }
  }
  Eigen::Map<RowMatrix>(r.commands, r.cmd_rows, n).row(i) = tau_m.transpose();
  s.tau.setZero(nv);
  for (int k = 0; k < n; ++k) s.tau[s.motor_idx[static_cast<std::size_t>(k)]] = tau_m[k];
}

#endif

// ============================================================================ part 4: dynamic terms
#if IN_PART(4)

namespace {
  void check_motor_vector(const State & s, const Eigen::VectorXd & x, const char * name) {
    require(x.size() == s.n_motors(), std::string(name) + " must have shape (n_motors,)");
  }
}  // namespace

// S^T rnea(q, S v, S_dot v), S known. One rnea pass with zero accelerations gives rnea(q, S v, 0)
// and the frames' classical accelerations, hence J_c_dot S v and the passive accelerations
// a_0 = S_dot v; rnea is affine in the accelerations: + M a_0.
Eigen::VectorXd State::bias(const Eigen::VectorXd & v) {
  compute_m();
  vtree.noalias() = s * v;
  t = pin::rnea(model, data, q, vtree, zero);
  if (closed) {
    // rnea fills only the accelerations with gravity (a_gf, the base accelerating at -g): a
    // uniform field adds the same classical acceleration to both frames, so their difference
    // is the one without gravity.
    for (pin::JointIndex i = 1; i < static_cast<pin::JointIndex>(model.njoints); ++i) data.a[i] = data.a_gf[i];
    const Eigen::Vector3d d = pin::getFrameClassicalAcceleration(model, data, joint_a, place_a, LWA).linear()
                              - pin::getFrameClassicalAcceleration(model, data, joint_b, place_b, LWA).linear();
    const Eigen::Vector2d ap = -jp_inv * d.head<2>();
    t.noalias() += m.col(p0) * ap[0];
    t.noalias() += m.col(p1) * ap[1];
  }
  return s.transpose() * t;
}

// b = rnea(q, v, 0) on cdata after stage_mass(q); closed robot: J_c_dot v, the difference of
// the closure frames' classical accelerations at zero joint accelerations (as in bias()).
void State::stage_bias(const Eigen::VectorXd & qv, const Eigen::VectorXd & vv) {
  tb = pin::rnea(model, cdata, qv, vv, zero);
  if (!closed) return;
  for (pin::JointIndex i = 1; i < static_cast<pin::JointIndex>(model.njoints); ++i) cdata.a[i] = cdata.a_gf[i];
  jdot_v = (pin::getFrameClassicalAcceleration(model, cdata, joint_a, place_a, LWA).linear()
            - pin::getFrameClassicalAcceleration(model, cdata, joint_b, place_b, LWA).linear()).head<2>();
}

// S^T rnea(q, S vm, S_dot vm) on cdata, as bias() computes it on data, with S = sm, M = tm and
// J_p^-1 = stage_jp_inv left there by the law; closed robot: also J_dot vm of closure frame a (its
// classical acceleration at zero tree accelerations, the base's -g taken back out, plus the
// passive accelerations S_dot vm through its Jacobian's x, y rows).
void State::stage_motor_bias(const Eigen::VectorXd & qv, const Eigen::VectorXd & vm) {
  vtree.noalias() = sm * vm;
  t = pin::rnea(model, cdata, qv, vtree, zero);
  if (!closed) {
    mb.noalias() = sm.transpose() * t;
    return;
  }
  for (pin::JointIndex i = 1; i < static_cast<pin::JointIndex>(model.njoints); ++i) cdata.a[i] = cdata.a_gf[i];
  const Eigen::Vector3d acc_a = pin::getFrameClassicalAcceleration(model, cdata, joint_a, place_a, LWA).linear();
  const Eigen::Vector3d d = acc_a - pin::getFrameClassicalAcceleration(model, cdata, joint_b, place_b, LWA).linear();
  const Eigen::Vector2d ap = -stage_jp_inv * d.head<2>();
  t.noalias() += tm.col(p0) * ap[0];
  t.noalias() += tm.col(p1) * ap[1];
  mb.noalias() = sm.transpose() * t;
  jdv = (acc_a + model.gravity.linear()).head<2>() + pja2.col(p0) * ap[0] + pja2.col(p1) * ap[1];
}

Eigen::VectorXd Engine::bias_forces(const Eigen::VectorXd & v) {
  check_motor_vector(*s_, v, "v");
  s_->compute_s();
  return s_->bias(v);
}

// a = H^-1 (tau - bias) [rad/s^2 or m/s^2].
Eigen::VectorXd Engine::forward_dynamics(const Eigen::VectorXd & v, const Eigen::VectorXd & tau) {
  State & s = *s_;
  check_motor_vector(s, v, "v"), check_motor_vector(s, tau, "tau");
  s.compute_h();
  if (s.llt.info() != Eigen::Success) throw SingularFailure("mass matrix is not positive definite", s.h.determinant());
  return s.llt.solve(tau - s.bias(v));
}

// tau = H a + bias [N m or N].
Eigen::VectorXd Engine::inverse_dynamics(const Eigen::VectorXd & v, const Eigen::VectorXd & a) {
  State & s = *s_;
  check_motor_vector(s, v, "v"), check_motor_vector(s, a, "a");
  s.compute_h();
  return s.h * a + s.bias(v);
}

// H, bias, J = top two rows of frame a's Jacobian (LOCAL_WORLD_ALIGNED) times S and
// J_dot = dJ_a S + J_a S_dot, S_dot's passive rows being -J_p^-1 dJ_c S (endpoint: frame a).
MotorDynamics Engine::motor_dynamics(const Eigen::VectorXd & v) {
  State & s = *s_;
  check_motor_vector(s, v, "v");
  s.compute_h();
  MotorDynamics out{s.h, s.bias(v), {}, {}, s.closed};  // bias leaves vtree = S v
  if (!s.closed) return out;
  pin::computeJointJacobiansTimeVariation(s.model, s.data, s.q, s.vtree);
  s.dja.setZero(6, s.nv), s.djb.setZero(6, s.nv);
  pin::getFrameJacobianTimeVariation(s.model, s.data, s.frame_a, LWA, s.dja);
  pin::getFrameJacobianTimeVariation(s.model, s.data, s.frame_b, LWA, s.djb);
  const Matrix2x sp_dot = -s.jp_inv * ((s.dja.topRows<2>() - s.djb.topRows<2>()) * s.s);
  Eigen::MatrixXd s_dot = Eigen::MatrixXd::Zero(s.nv, s.n_motors());
  s_dot.row(s.p0) = sp_dot.row(0), s_dot.row(s.p1) = sp_dot.row(1);
  out.jac = s.ja.topRows<2>() * s.s, out.jac_dot = s.dja.topRows<2>() * s.s + s.ja.topRows<2>() * s_dot;
  return out;
}

// Along a path q(s) in motor coordinates with derivatives dq = q'(s), ddq = q''(s): row i's loop
// closed from row i-1's configuration (row 0's from guess), then tau = H q'' s_dot^2 + H q' s_ddot
// + bias(q' s_dot) = a s_ddot + b s_dot^2 + c, the bias being quadratic in the speed plus gravity.
PathTerms Engine::path_terms(const Eigen::VectorXd & guess, const RowMatrix & q, const RowMatrix & dq,
                             const RowMatrix & ddq) {
  State & s = *s_;
  const int n = s.n_motors();
  const Eigen::Index rows = q.rows();
  require(q.cols() == n && dq.rows() == rows && dq.cols() == n && ddq.rows() == rows && ddq.cols() == n,
          "q, dq and ddq must have shape (N, n_motors)");
  require_finite(q, "q"), require_finite(dq, "dq"), require_finite(ddq, "ddq");
  PathTerms out;
  out.trees.resize(rows, s.nv), out.a.resize(rows, n), out.b.resize(rows, n), out.c.resize(rows, n);
  out.s.resize(rows, static_cast<Eigen::Index>(s.nv) * n);
  Eigen::VectorXd g = guess;
  const Eigen::VectorXd still = Eigen::VectorXd::Zero(n);
  for (Eigen::Index i = 0; i < rows; ++i) {
    if (g.size() == s.nv)
      for (int k = 0; k < n; ++k) g[s.motor_idx[static_cast<std::size_t>(k)]] = q(i, k);
    close(g);
    g = s.q;
    s.compute_h();
    const Eigen::VectorXd c = s.bias(still);
    const Eigen::VectorXd d = dq.row(i).transpose(), dd = ddq.row(i).transpose();
    out.c.row(i) = c.transpose();
    out.a.row(i) = (s.h * d).transpose();
    out.b.row(i) = (s.h * dd + s.bias(d) - c).transpose();
    out.trees.row(i) = s.q.transpose();
    for (int r = 0; r < s.nv; ++r)
      for (int k = 0; k < n; ++k) out.s(i, static_cast<Eigen::Index>(r) * n + k) = s.s(r, k);
  }
  return out;
}

Eigen::VectorXd Engine::tree_rnea(const Eigen::VectorXd & q, const Eigen::VectorXd & v, const Eigen::VectorXd & a) {
  const int nv = s_->nv;
  require(q.size() == nv && v.size() == nv && a.size() == nv, "q, v, a must have shape (nv,)");
  std::lock_guard<std::mutex> lock(busy_);
  return pin::rnea(s_->model, s_->cdata, q, v, a);
}

#endif

// ============================================================================ part 4: stepping
#if IN_PART(4)

namespace {
  // Stage vector (q, v, a): a from M a + b = tau + J_c^T lambda, J_c a = -J_c_dot v, by the
  // Schur complement: a_free = M^-1 (tau - b), Y = M^-1 J_c^T (one sparse Cholesky solve of
  // the three columns), (J_c Y) lambda = -J_c_dot v - J_c a_free, a = a_free + Y lambda.
  // finish() after stage_mass(q) of the same stage (a law may read its terms in between).
  // The copies to VectorXd keep to one instantiation of crba and rnea.
  void finish(State & s, Eigen::VectorXd & stage) {
    // (Here, not in stage_mass: part 3 then needs no cholesky header, ~0.4 GB less to compile.)
    pin::cholesky::decompose(s.model, s.cdata);
    s.stage_bias(s.qs, s.vs);
    s.free_a = s.tau - s.tb;
    if (s.damped) s.free_a.noalias() -= s.damping.cwiseProduct(s.vs);
    if (!s.coulomb_idx.empty()) s.free_a -= s.fric;
    if (s.closed) {
      s.rhs3.col(0) = s.free_a;
      s.rhs3.rightCols<2>() = s.pjc.transpose();
      pin::cholesky::solve(s.model, s.cdata, s.rhs3);
      const auto minv_jt = s.rhs3.rightCols<2>();
      const Eigen::Matrix2d delassus = s.pjc * minv_jt;
      const Eigen::Vector2d rhs = -s.jdot_v - s.pjc * s.rhs3.col(0);
      s.free_a = s.rhs3.col(0);
      s.free_a.noalias() += minv_jt * delassus.llt().solve(rhs);
    } else {
      pin::cholesky::solve(s.model, s.cdata, s.free_a);
    }
    stage.tail(s.nv) = s.free_a;
  }

  void begin(State & s, const Eigen::VectorXd & stage) {
    s.qs = stage.head(s.nv), s.vs = stage.segment(s.nv, s.nv);
    s.stage_mass(s.qs);
  }

  void evaluate(State & s, Eigen::VectorXd & stage) {
    begin(s, stage);
    finish(s, stage);
  }

  // One step of y = (q, v) in place from sample i. Stage 0 also places the closure frames;
  // with a model-based law due at this tick (law != nullptr) its torque is set from stage 0's
  // terms and clipped to mlim; past projection_threshold the state is projected (and written
  // back to states[i]). Returns OK, CONTROLLER (the law met a singularity) or PROJECTION.
  int step(State & s, Eigen::VectorXd & y, Eigen::Map<RowMatrix> & st, Eigen::Map<RowMatrix> & tp, int i, double h,
           int method, Engine * engine, const Run * law, const double * mlim) {
    const int n2 = 2 * s.nv;
    Eigen::VectorXd & s0 = s.stage[0];
    s0.head(n2) = y;
    const bool coulomb = !s.coulomb_idx.empty();
    if (coulomb) s.fric.setZero();
    begin(s, s0);
    if (law != nullptr) {
      try {
        engine->model_law(*law, i, y);
      } catch (const SingularFailure &) {  // the Python side reports it as the controller's error
        return CONTROLLER;
      }
      if (law->delay > 0) {  // apply the command of `delay` ticks ago, keep this one
        Eigen::VectorXd & slot = s.ring[static_cast<std::size_t>(s.ticks % law->delay)];
        if (s.ticks >= law->delay) slot.swap(s.tau);
        else slot = s.tau, s.tau.setZero(s.nv);
      }
      ++s.ticks;
      const Eigen::Map<const Eigen::VectorXd> lim(mlim, s.nv);
      s.tau = s.tau.cwiseMax(-lim).cwiseMin(lim);
    }
    finish(s, s0);
    if (s.closed) {
      if ((s.tip_a - s.tip_b).norm() > s.settings.projection_threshold) {
        if (!s.project(y)) return PROJECTION;
        st.row(i) = y.transpose();
        s0.head(n2) = y;
        evaluate(s, s0);
      }
      tp.row(i).head<3>() = s.tip_a.transpose();
      tp.row(i).tail<3>() = s.tip_b.transpose();
    }
    if (coulomb) {  // held over the step, from the speeds one step ahead
      s.coulomb_torque(s0, h);
      evaluate(s, s0);
    }
    // The updates are written as the Python backend evaluates them (the same roundings).
    if (method == EULER) {
      y += h * s0.tail(n2);
      return OK;
    }
    if (method == SEMI_IMPLICIT_EULER) {
      y.tail(s.nv) += h * s0.tail(s.nv);
      y.head(s.nv) += h * y.tail(s.nv);
      return OK;
    }
    // Stage j input: y + c_j k_{j-1}, k = (v, a) = stage.tail(2 nv); the update is written as
    // NumPy evaluates y + (h/6) * (k0 + 2*k1 + 2*k2 + k3).
    const double c[3] = {0.5 * h, 0.5 * h, h};
    for (int j = 1; j < 4; ++j) {
      s.stage[j].head(n2) = y + c[j - 1] * s.stage[j - 1].tail(n2);
      evaluate(s, s.stage[j]);
    }
    const auto k0 = s.stage[0].tail(n2), k1 = s.stage[1].tail(n2), k2 = s.stage[2].tail(n2), k3 = s.stage[3].tail(n2);
    y += (h / 6.0) * (((k0 + 2.0 * k1) + 2.0 * k2) + k3);
    return OK;
  }
}  // namespace

Eigen::VectorXd Engine::constraint_dynamics(const Eigen::VectorXd & q, const Eigen::VectorXd & v,
                                            const Eigen::VectorXd & tau) {
  State & s = *s_;
  require(q.size() == s.nv && v.size() == s.nv && tau.size() == s.nv, "q, v, tau must have shape (nv,)");
  std::lock_guard<std::mutex> lock(busy_);
  Eigen::VectorXd stage(3 * s.nv);
  stage << q, v, Eigen::VectorXd::Zero(s.nv);
  s.tau = tau;
  evaluate(s, stage);
  return stage.tail(s.nv);
}

void Engine::check(const Run & r) const {
  const long long nv = s_->nv;
  require(r.cols == 2 * nv, "states must have shape (N, 2 nv)");
  require(r.tip_cols == 6 && (!s_->closed || r.tip_rows >= r.rows), "tips must have shape (>= N, 6)");
  require_index(r.start >= 0 && r.start <= r.stop && r.stop <= r.rows - 1,
                "steps " + std::to_string(r.start) + " .. " + std::to_string(r.stop) + " out of range for "
                  + std::to_string(r.rows) + " samples");
  require(r.h > 0.0 && std::isfinite(r.h), "h must be positive and finite");
  require(r.max_speed2 > 0.0, "max_speed2 must be positive");
  require(r.method == RK4 || r.method == EULER || r.method == SEMI_IMPLICIT_EULER, "method must be 0, 1 or 2");
  if (r.kind != 0) {
    const long long n = s_->n_motors();
    std::string valid;
    for (const Code & c : LAW_CODES) valid += (valid.empty() ? "" : ", ") + std::string(c.name) + " " + std::to_string(c.code);
    require(r.kind >= GRAVITY_PD && r.kind <= PD, "unknown law code " + std::to_string(r.kind) + "; valid: " + valid);
    require(r.off_rows >= r.stop && r.off_cols == n, "law.pd_offset must have shape (>= stop, n_motors)");
    require(r.kind == PD || (r.ref_rows >= r.stop && r.ref_cols == (r.kind == FEEDFORWARD_TASK ? 2 : n)),
            "law.reference must have shape (>= stop, 2) for a task-space feedforward, (>= stop, n_motors) otherwise");
    require(r.kind != FEEDFORWARD_TASK || (s_->closed && n == 2),
            "a task-space feedforward needs a closed robot with two motors");
    require(r.cmd_rows >= r.stop && r.cmd_cols == n, "commands must have shape (>= stop, n_motors)");
    require((Eigen::Map<const Eigen::VectorXd>(r.lim, nv).array() >= 0.0).all(), "lim must be >= 0 (inf: no limit)");
    require(r.every >= 1, "every must be >= 1");
    require(r.delay >= 0, "delay must be >= 0");
    return;
  }
  if (!r.law) return;
  require(r.off_rows >= r.stop && r.off_cols == nv, "offsets must have shape (>= stop, nv)");
  require(r.gain_rows == nv && r.gain_cols == 2 * nv, "gain must have shape (nv, 2 nv)");
  require((Eigen::Map<const Eigen::VectorXd>(r.lim, nv).array() >= 0.0).all(), "lim must be >= 0 (inf: no limit)");
  require(r.every >= 1, "every must be >= 1");
}

// RK4 over steps start .. stop - 1: states[i + 1] from states[i], tips[i] at states[i].
// Returns (OK, stop), (PROJECTION, i) (sample i could not be projected) or (SPEED or NON_FINITE,
// i + 1) (sample i + 1 is too fast or not finite): the status and the number of valid samples.
std::pair<int, int> Engine::run(const Run & r) {
  check(r);
  std::lock_guard<std::mutex> lock(busy_);
  State & s = *s_;
  const int nv = s.nv, start = static_cast<int>(r.start), stop = static_cast<int>(r.stop);
  Eigen::Map<RowMatrix> st(r.states, r.rows, r.cols), tp(r.tips, r.tip_rows, r.tip_cols);
  const Eigen::Map<const RowMatrix> off(r.offsets, r.law ? r.off_rows : 0, nv), gain(r.gain, r.law ? nv : 0, 2 * nv);
  const Eigen::Map<const Eigen::VectorXd> lim(r.lim, r.law ? nv : 0);
  if (!r.law && r.kind == 0) s.tau = Eigen::Map<const Eigen::VectorXd>(r.tau, nv);
  Eigen::VectorXd y = st.row(start).transpose();
  s.ticks = 0;
  s.ring.assign(static_cast<std::size_t>(r.kind != 0 ? r.delay : 0), Eigen::VectorXd::Zero(nv));
  for (int i = start; i < stop; ++i) {
    const bool tick = (i - start) % r.every == 0;
    if (r.law && tick) {
      s.tau = off.row(i).transpose();
      s.tau.noalias() -= gain * y;
      s.tau = s.tau.cwiseMax(-lim).cwiseMin(lim);
    }
    const int status = step(s, y, st, tp, i, r.h, r.method, this, r.kind != 0 && tick ? &r : nullptr, r.lim);
    if (status == CONTROLLER) return {CONTROLLER, i + 1};
    if (status == PROJECTION) return {PROJECTION, i};
    st.row(i + 1) = y.transpose();
    const double vv = y.tail(nv).squaredNorm();
    if (!(vv < r.max_speed2)) return {std::isfinite(vv) ? SPEED : NON_FINITE, i + 1};
  }
  // A run that reaches the last sample of the arrays places its closure frames there too.
  if (s.closed && stop == r.rows - 1) {
    pin::forwardKinematics(s.model, s.cdata, Eigen::VectorXd(y.head(nv)));
    tp.row(stop).head<3>() = s.cdata.oMi[s.joint_a].act(s.place_a.translation()).transpose();
    tp.row(stop).tail<3>() = s.cdata.oMi[s.joint_b].act(s.place_b.translation()).transpose();
  }
  return {OK, stop};
}

#endif

// ============================================================================ part 1: the module
#if IN_PART(1)

  #include <Eigen/Cholesky>
  #include <pybind11/eigen.h>
  #include <pybind11/numpy.h>
  #include <pybind11/pybind11.h>
  #include <pybind11/stl.h>

namespace py = pybind11;
using InArray = py::array_t<double, py::array::c_style | py::array::forcecast>;  // read-only inputs

namespace {
  // The caller's states / tips: float64, 2-D, C-contiguous, writable (written in place).
  double * writable(py::array & a, const char * name, long long & rows, long long & cols) {
    const std::string n(name);
    require(a.dtype().is(py::dtype::of<double>()), n + " must be a float64 array");
    require(a.ndim() == 2, n + " must be 2-D");
    require((a.flags() & py::array::c_style) != 0, n + " must be C-contiguous");
    require(a.writeable(), n + " must be writable");
    rows = a.shape(0), cols = a.shape(1);
    return static_cast<double *>(a.mutable_data());
  }

  const double * matrix_in(const InArray & a, const char * name, long long & rows, long long & cols) {
    require(a.ndim() == 2, std::string(name) + " must be 2-D");
    rows = a.shape(0), cols = a.shape(1);
    return a.data();
  }

  const double * vector_in(const InArray & a, int n, const char * name) {
    require(a.ndim() == 1 && a.shape(0) == n, std::string(name) + " must have shape (" + std::to_string(n) + ",)");
    return a.data();
  }

  // The checks with the GIL held, then the loop without it (the caller's frame keeps the arrays).
  std::pair<int, int> run_released(Engine & e, py::array & states, py::array & tips, Run & r) {
    r.states = writable(states, "states", r.rows, r.cols);
    r.tips = writable(tips, "tips", r.tip_rows, r.tip_cols);
    e.check(r);
    py::gil_scoped_release release;
    return e.run(r);
  }
}  // namespace

PYBIND11_MODULE(_engine, m) {
  m.doc() = "Compiled engine of pinfivebar on Pinocchio's C++ algorithms (internal).";
  // The code tables, name -> code: STATUS, LAWS, INTEGRATORS.
  const std::pair<const char *, const Code *> tables[] = {{"STATUS", STATUS_CODES}, {"LAWS", LAW_CODES},
                                                          {"INTEGRATORS", METHOD_CODES}};
  const std::size_t sizes[] = {std::size(STATUS_CODES), std::size(LAW_CODES), std::size(METHOD_CODES)};
  for (std::size_t t = 0; t < 3; ++t) {
    py::dict table;
    for (std::size_t k = 0; k < sizes[t]; ++k) table[tables[t].second[k].name] = tables[t].second[k].code;
    m.attr(tables[t].first) = table;
  }
  m.attr("COULOMB_DEADBAND") = COULOMB_DEADBAND;

  // ClosureFailure(message, residual) and SingularFailure(message, det): Exception subclasses.
  PYBIND11_CONSTINIT static py::gil_safe_call_once_and_store<py::object> closure_type, singular_type;
  closure_type.call_once_and_store_result(
    [&]() { return py::object(py::exception<ClosureFailure>(m, "ClosureFailure", PyExc_Exception)); });
  singular_type.call_once_and_store_result(
    [&]() { return py::object(py::exception<SingularFailure>(m, "SingularFailure", PyExc_Exception)); });
  py::register_exception_translator([](std::exception_ptr p) {
    auto raise = [](const py::object & type, const ValuedFailure & e) {
      PyErr_SetObject(type.ptr(), py::make_tuple(e.what(), e.value).ptr());
    };
    try {
      if (p) std::rethrow_exception(p);
    } catch (const ClosureFailure & e) { raise(closure_type.get_stored(), e); }
    catch (const SingularFailure & e) { raise(singular_type.get_stored(), e); }
  });

  // coulomb_step(mass, v_free, rows, friction, h) -> (speeds, multipliers, stuck, solves): the
  // engine's Coulomb step on its own (pinfivebar.backends.coulomb.coulomb_step's twin).
  m.def(
    "coulomb_step",
    [](const Eigen::MatrixXd & mass, const Eigen::VectorXd & v_free, const Eigen::MatrixXd & rows,
       const Eigen::VectorXd & friction, double h) {
      const long long n = rows.cols();
      require(mass.rows() == n && mass.cols() == n && v_free.size() == n && friction.size() == rows.rows(),
              "mass (n, n), v_free (n,), rows (k, n) and friction (k,) must agree");
      require(n >= 1 && mass.allFinite() && v_free.allFinite() && rows.allFinite() && friction.allFinite() &&
                (friction.array() >= 0.0).all() && h > 0.0 && std::isfinite(h),
              "the arguments must be finite, friction >= 0 and h > 0");
      require(Eigen::LLT<Eigen::MatrixXd>(mass).info() == Eigen::Success, "mass must be positive definite");
      const CoulombStep r = coulomb_step(mass, v_free, rows, friction, h);
      return py::make_tuple(r.speeds, r.multipliers, r.stuck, r.solves);
    },
    py::arg("mass"), py::arg("v_free"), py::arg("rows"), py::arg("friction"), py::arg("h"));

  py::class_<Settings>(m, "Settings", "Tolerances and iteration counts of the engine.")
    .def(py::init([](double closure_tolerance, int closure_max_iterations, double projection_threshold,
                     double projection_tolerance, int projection_max_iterations) {
           const Settings s{closure_tolerance, closure_max_iterations, projection_threshold, projection_tolerance,
                            projection_max_iterations};
           s.validate();
           return s;
         }),
         py::kw_only(), py::arg("closure_tolerance"), py::arg("closure_max_iterations"),
         py::arg("projection_threshold"), py::arg("projection_tolerance"), py::arg("projection_max_iterations"))
  #define PINFIVEBAR_READONLY(f) .def_readonly(#f, &Settings::f)
    PINFIVEBAR_READONLY(closure_tolerance) PINFIVEBAR_READONLY(closure_max_iterations)
    PINFIVEBAR_READONLY(projection_threshold) PINFIVEBAR_READONLY(projection_tolerance)
    PINFIVEBAR_READONLY(projection_max_iterations);

  py::class_<Engine>(m, "Engine", "The robot's tree rebuilt in C++ (see the module source).")
    .def(py::init<const std::vector<int> &, const std::vector<int> &, const RowMatrix &,
                  const std::vector<Eigen::Matrix4d> &, const std::vector<double> &, const RowMatrix &,
                  const std::vector<Eigen::Matrix3d> &, const Eigen::VectorXd &, const Eigen::Vector3d &,
                  const std::vector<int> &, const Settings &>(),
         py::arg("parents"), py::arg("kinds"), py::arg("axes"), py::arg("placements"), py::arg("masses"),
         py::arg("levers"), py::arg("inertias"), py::arg("armature"), py::arg("gravity"), py::arg("motor_idx"),
         py::arg("settings"))
    .def("set_closure", &Engine::set_closure, py::arg("joint_a"), py::arg("placement_a"), py::arg("joint_b"),
         py::arg("placement_b"), py::arg("passive_idx"), py::arg("det_tolerance"))
    .def("set_friction", &Engine::set_friction, py::arg("damping"), py::arg("coulomb"))
    .def("close", &Engine::close, py::arg("guess"))
    .def("set_configuration", &Engine::set_configuration, py::arg("q_full"))
    .def("configuration", &Engine::configuration)
    .def("null_space", &Engine::null_space)
    .def("mass_matrix", &Engine::mass_matrix)
    .def("bias_forces", &Engine::bias_forces, py::arg("v"))
    .def("forward_dynamics", &Engine::forward_dynamics, py::arg("v"), py::arg("tau"))
    .def("inverse_dynamics", &Engine::inverse_dynamics, py::arg("v"), py::arg("a"))
    .def("motor_dynamics",
         [](Engine & e, const Eigen::VectorXd & v) -> py::tuple {
           const MotorDynamics d = e.motor_dynamics(v);
           if (!d.closed) return py::make_tuple(d.h, d.bias, py::none(), py::none());
           return py::make_tuple(d.h, d.bias, d.jac, d.jac_dot);
         },
         py::arg("v"))
    .def("path_terms",
         [](Engine & e, const Eigen::VectorXd & guess, const RowMatrix & q, const RowMatrix & dq,
            const RowMatrix & ddq) -> py::tuple {
           const PathTerms t = e.path_terms(guess, q, dq, ddq);
           return py::make_tuple(t.trees, t.a, t.b, t.c, t.s);
         },
         py::arg("guess"), py::arg("q"), py::arg("dq"), py::arg("ddq"))
    .def("tree_mass_matrix", &Engine::tree_mass_matrix, py::arg("q"))
    .def("tree_rnea", &Engine::tree_rnea, py::arg("q"), py::arg("v"), py::arg("a"))
    .def("constraint_dynamics", &Engine::constraint_dynamics, py::arg("q"), py::arg("v"), py::arg("tau"))
    .def("hold",
         [](Engine & e, py::array states, py::array tips, int start, int n_steps, const InArray & tau, double h,
            double max_speed2, int method) {
           require_index(n_steps >= 0, "n_steps must be >= 0");
           Run r;
           r.start = start, r.stop = static_cast<long long>(start) + n_steps, r.h = h, r.max_speed2 = max_speed2;
           r.method = method;
           r.tau = vector_in(tau, e.nv(), "tau");
           return run_released(e, states, tips, r);
         },
         py::arg("states"), py::arg("tips"), py::arg("start"), py::arg("n_steps"), py::arg("tau"), py::arg("h"),
         py::arg("max_speed2"), py::arg("method") = static_cast<int>(RK4))
    .def("run_law",
         [](Engine & e, py::array states, py::array tips, int start, int stop, const InArray & offsets,
            const InArray & gain, const InArray & lim, int every, double h, double max_speed2, int method) {
           Run r;
           r.start = start, r.stop = stop, r.h = h, r.max_speed2 = max_speed2, r.law = true, r.every = every;
           r.method = method;
           r.offsets = matrix_in(offsets, "offsets", r.off_rows, r.off_cols);
           r.gain = matrix_in(gain, "gain", r.gain_rows, r.gain_cols);
           r.lim = vector_in(lim, e.nv(), "lim");
           return run_released(e, states, tips, r);
         },
         py::arg("states"), py::arg("tips"), py::arg("start"), py::arg("stop"), py::arg("offsets"), py::arg("gain"),
         py::arg("lim"), py::arg("every"), py::arg("h"), py::arg("max_speed2"),
         py::arg("method") = static_cast<int>(RK4))
    .def("run_model_law",
         // spec: a pinfivebar.backends.laws.LawRun (lim, every, h, max_speed2, method, delay and
         // law: code, pd_offset, reference, kp, kd, jacobian_tolerance), read once per run.
         [](Engine & e, py::array states, py::array tips, py::array commands, int start, int stop,
            const py::object & spec) {
           const py::object law = spec.attr("law");
           // The arrays stay alive in this frame while the engine reads them.
           const InArray pd_off = py::cast<InArray>(law.attr("pd_offset")), ref = py::cast<InArray>(law.attr("reference"));
           const InArray kp = py::cast<InArray>(law.attr("kp")), kd = py::cast<InArray>(law.attr("kd"));
           const InArray lim = py::cast<InArray>(spec.attr("lim"));
           Run r;
           r.start = start, r.stop = stop, r.h = spec.attr("h").cast<double>();
           r.max_speed2 = spec.attr("max_speed2").cast<double>(), r.every = spec.attr("every").cast<int>();
           r.method = spec.attr("method").cast<int>(), r.delay = spec.attr("delay").cast<int>();
           r.kind = law.attr("code").cast<int>(), r.jacobian_tolerance = law.attr("jacobian_tolerance").cast<double>();
           r.friction = law.attr("friction").cast<bool>();
           r.kp = vector_in(kp, e.n_motors(), "law.kp"), r.kd = vector_in(kd, e.n_motors(), "law.kd");
           r.lim = vector_in(lim, e.nv(), "lim");
           r.pd_off = matrix_in(pd_off, "law.pd_offset", r.off_rows, r.off_cols);
           r.ref = matrix_in(ref, "law.reference", r.ref_rows, r.ref_cols);
           r.commands = writable(commands, "commands", r.cmd_rows, r.cmd_cols);
           return run_released(e, states, tips, r);
         },
         py::arg("states"), py::arg("tips"), py::arg("commands"), py::arg("start"), py::arg("stop"),
         py::arg("spec"));
}

#endif
