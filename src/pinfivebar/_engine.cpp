// Compiled engine of pinfivebar, on Pinocchio's header-only C++ templates.
//
// The Python package builds a Pinocchio model of the robot's tree; this module rebuilds
// the same tree in C++ from the numbers of that model (joint kinds and axes, placements,
// inertias, armature, gravity and, for a closed robot, the two closure frames) and runs,
// with no Python in between:
//
//   - motor-coordinate terms at a "current configuration" q (set by close(), a Newton
//     solve on the passive angles from a full starting guess given by Python, or by
//     set_configuration()): S = d q_tree / d q_motor, H = S^T M S (crba),
//     bias = S^T rnea(q, S v, S_dot v), a = H^-1 (tau - bias), endpoint Jacobians;
//   - fixed-step RK4 on pinocchio::constraintDynamics in tree coordinates with a torque held
//     over a number of steps or an affine state-feedback law sampled every few steps,
//     recording states and closure-frame positions, watching the speed and projecting the
//     state back onto the loop when it drifts.
//
// A serial robot (no set_closure) goes through the same code: every joint is a motor, S is
// the identity (up to the order of motor_idx) and constraintDynamics gets no constraint.
// Units are SI: rad or m, rad/s or m/s, N m or N, kg, kg m^2, s.
//
// Every tolerance and iteration count comes from Settings (from Python); the only constant
// here is the "exactly singular" guard of the projection (the smallest positive double).
//
// Build cost: Pinocchio's default joint collection is a 25-type boost::variant and every
// algorithm visitor is instantiated for every type. The collection below holds the 8 joint
// types the engine can rebuild (revolute and prismatic, aligned or not), which cuts the
// compile time and memory several fold.

// Pinocchio's ModelTpl::addJoint and DataTpl's constructor look for mimic joints with
// boost::get<JointModelMimicTpl<...>>, a static error (strict get) on a collection without
// mimic joints; relaxed get returns the null pointer it should. Before any Boost header.
#define BOOST_VARIANT_USE_RELAXED_GET_BY_DEFAULT

#include <cmath>
#include <limits>
#include <mutex>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Cholesky>
#include <Eigen/LU>

#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

// Every algorithm header includes pinocchio/multibody.hpp itself (Pinocchio 4.1), so there
// is no narrower include: these are the algorithms used, nothing more.
#include <pinocchio/algorithm/constrained-dynamics.hpp>  // also crba, cholesky
#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/jacobian.hpp>
#include <pinocchio/algorithm/rnea.hpp>

namespace py = pybind11;
namespace pin = pinocchio;

// ------------------------------------------------------------------------- joint collection
// The subset of pinocchio::JointCollectionDefaultTpl (joint-collection.hxx) the engine uses.
template<typename _Scalar, int _Options>
struct JointCollectionEngineTpl
{
  typedef _Scalar Scalar;
  static constexpr int Options = _Options;

  typedef pin::JointModelRevoluteTpl<Scalar, Options, 0> JointModelRX;
  typedef pin::JointModelRevoluteTpl<Scalar, Options, 1> JointModelRY;
  typedef pin::JointModelRevoluteTpl<Scalar, Options, 2> JointModelRZ;
  typedef pin::JointModelRevoluteUnalignedTpl<Scalar, Options> JointModelRevoluteUnaligned;
  typedef pin::JointModelPrismaticTpl<Scalar, Options, 0> JointModelPX;
  typedef pin::JointModelPrismaticTpl<Scalar, Options, 1> JointModelPY;
  typedef pin::JointModelPrismaticTpl<Scalar, Options, 2> JointModelPZ;
  typedef pin::JointModelPrismaticUnalignedTpl<Scalar, Options> JointModelPrismaticUnaligned;
  typedef boost::variant<
    JointModelRX, JointModelRY, JointModelRZ, JointModelRevoluteUnaligned, JointModelPX,
    JointModelPY, JointModelPZ, JointModelPrismaticUnaligned>
    JointModelVariant;

  typedef pin::JointDataRevoluteTpl<Scalar, Options, 0> JointDataRX;
  typedef pin::JointDataRevoluteTpl<Scalar, Options, 1> JointDataRY;
  typedef pin::JointDataRevoluteTpl<Scalar, Options, 2> JointDataRZ;
  typedef pin::JointDataRevoluteUnalignedTpl<Scalar, Options> JointDataRevoluteUnaligned;
  typedef pin::JointDataPrismaticTpl<Scalar, Options, 0> JointDataPX;
  typedef pin::JointDataPrismaticTpl<Scalar, Options, 1> JointDataPY;
  typedef pin::JointDataPrismaticTpl<Scalar, Options, 2> JointDataPZ;
  typedef pin::JointDataPrismaticUnalignedTpl<Scalar, Options> JointDataPrismaticUnaligned;
  typedef boost::variant<
    JointDataRX, JointDataRY, JointDataRZ, JointDataRevoluteUnaligned, JointDataPX, JointDataPY,
    JointDataPZ, JointDataPrismaticUnaligned>
    JointDataVariant;
};

using Model = pin::ModelTpl<double, 0, JointCollectionEngineTpl>;
using Data = pin::DataTpl<double, 0, JointCollectionEngineTpl>;
using RowMatrix = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
using Matrix6x = Eigen::Matrix<double, 6, Eigen::Dynamic>;
using Matrix2x = Eigen::Matrix<double, 2, Eigen::Dynamic>;
using ConstraintModels =
  std::vector<pin::RigidConstraintModel, Eigen::aligned_allocator<pin::RigidConstraintModel>>;
using ConstraintDatas =
  std::vector<pin::RigidConstraintData, Eigen::aligned_allocator<pin::RigidConstraintData>>;
// Read-only array arguments: converted to C-contiguous float64 if needed (they are inputs).
using InArray = py::array_t<double, py::array::c_style | py::array::forcecast>;

namespace
{
  constexpr pin::ReferenceFrame LWA = pin::LOCAL_WORLD_ALIGNED;

  // Integration outcome codes (module attributes of the same names).
  enum Status : int
  {
    OK = 0,
    SPEED = 1,       // |v_tree|^2 reached max_speed2
    NON_FINITE = 2,  // the state became NaN or infinite
    PROJECTION = 3,  // the state could not be projected back onto the loop
  };

  // Failures carrying one number, raised in Python as <Type>(message, value).
  struct ValuedFailure : std::runtime_error
  {
    double value;
    ValuedFailure(const std::string & message, double v) : std::runtime_error(message), value(v) {}
  };
  struct ClosureFailure : ValuedFailure  // value: closure residual |p_a - p_b| [m]
  {
    using ValuedFailure::ValuedFailure;
  };
  struct SingularFailure : ValuedFailure  // value: det J_p, or det H
  {
    using ValuedFailure::ValuedFailure;
  };

  void require(bool ok, const std::string & what)
  {
    if (!ok)
      throw std::invalid_argument(what);
  }

  void require_index(bool ok, const std::string & what)
  {
    if (!ok)
      throw std::out_of_range(what);
  }

  template<typename Derived>
  void require_finite(const Eigen::DenseBase<Derived> & x, const std::string & name)
  {
    require(x.allFinite(), name + " must be finite");
  }

  pin::SE3 se3(const Eigen::Matrix4d & h)
  {
    require_finite(h, "placements");
    return pin::SE3(Eigen::Matrix3d(h.topLeftCorner<3, 3>()), Eigen::Vector3d(h.topRightCorner<3, 1>()));
  }

  // A caller's float64 C-contiguous writable 2-D array seen as a row-major matrix (no copy:
  // the engine writes into it).
  Eigen::Map<RowMatrix> writable(py::array & a, const char * name)
  {
    const std::string n(name);
    require(a.dtype().is(py::dtype::of<double>()), n + " must be a float64 array");
    require(a.ndim() == 2, n + " must be 2-D");
    require((a.flags() & py::array::c_style) != 0, n + " must be C-contiguous");
    require(a.writeable(), n + " must be writable");
    return Eigen::Map<RowMatrix>(static_cast<double *>(a.mutable_data()), a.shape(0), a.shape(1));
  }

  Eigen::Map<const RowMatrix> matrix_in(const InArray & a, const char * name)
  {
    require(a.ndim() == 2, std::string(name) + " must be 2-D");
    return Eigen::Map<const RowMatrix>(a.data(), a.shape(0), a.shape(1));
  }

  Eigen::Map<const Eigen::VectorXd> vector_in(const InArray & a, Eigen::Index n, const char * name)
  {
    require(a.ndim() == 1 && a.shape(0) == n,
            std::string(name) + " must have shape (" + std::to_string(n) + ",)");
    return Eigen::Map<const Eigen::VectorXd>(a.data(), n);
  }
} // namespace

// ------------------------------------------------------------------------- settings
// Numerical policy, all from Python (pinfivebar.model.settings.Settings.engine_values()).
struct Settings
{
  double closure_tolerance;        // close(): Newton stops at |p_a - p_b| <= this [m]
  int closure_max_iterations;      // close(): residual evaluations before ClosureFailure
  double projection_threshold;     // stepping: project when |p_a - p_b| > this [m] (inf: never)
  double projection_tolerance;     // projection Newton stops at |p_a - p_b| <= this [m]
  int projection_max_iterations;   // projection: residual evaluations before PROJECTION
  double prox_absolute_accuracy;   // pinocchio::ProximalSettings of constraintDynamics
  double prox_relative_accuracy;
  double prox_mu;                  // proximal regularisation (>= 0)
  int prox_max_iterations;

  void validate() const
  {
    auto positive = [](double x, bool inf_ok, const char * name) {
      require(x > 0.0 && (inf_ok || std::isfinite(x)), std::string(name) + " must be positive");
    };
    positive(closure_tolerance, false, "closure_tolerance");
    positive(projection_threshold, true, "projection_threshold");
    positive(projection_tolerance, false, "projection_tolerance");
    positive(prox_absolute_accuracy, false, "prox_absolute_accuracy");
    positive(prox_relative_accuracy, false, "prox_relative_accuracy");
    require(prox_mu >= 0.0 && std::isfinite(prox_mu), "prox_mu must be finite and >= 0");
    require(closure_max_iterations >= 1, "closure_max_iterations must be >= 1");
    require(projection_max_iterations >= 1, "projection_max_iterations must be >= 1");
    require(prox_max_iterations >= 1, "prox_max_iterations must be >= 1");
  }
};

// ------------------------------------------------------------------------- engine
class Engine
{
public:
  // kinds[j]: 0, 1, 2 revolute about x, y, z of the joint frame, 3 revolute about axes[j];
  // 4, 5, 6 prismatic along x, y, z, 7 prismatic along axes[j]. parents[j] is the parent
  // of joint j + 1 (0: the universe). Inertias: mass [kg], centre of mass in the joint
  // frame (levers) [m], rotational inertia about the centre of mass [kg m^2].
  Engine(
    const std::vector<int> & parents,
    const std::vector<int> & kinds,
    const RowMatrix & axes,
    const std::vector<Eigen::Matrix4d> & placements,
    const std::vector<double> & masses,
    const RowMatrix & levers,
    const std::vector<Eigen::Matrix3d> & inertias,
    const Eigen::VectorXd & armature,
    const Eigen::Vector3d & gravity,
    const std::vector<int> & motor_idx,
    const Settings & settings)
  : settings_(settings)
  , prox_(settings.prox_absolute_accuracy, settings.prox_relative_accuracy, settings.prox_mu,
          settings.prox_max_iterations)
  , motor_idx_(motor_idx)
  {
    settings_.validate();
    const std::size_t n = parents.size();
    require(n >= 1, "the tree needs at least one joint");
    require(kinds.size() == n && placements.size() == n && masses.size() == n
              && inertias.size() == n && static_cast<std::size_t>(axes.rows()) == n
              && static_cast<std::size_t>(levers.rows()) == n,
            "parents, kinds, axes, placements, masses, levers, inertias: different lengths");
    require(axes.cols() == 3 && levers.cols() == 3, "axes and levers must have shape (n, 3)");
    require_finite(axes, "axes");
    require_finite(levers, "levers");
    for (std::size_t j = 0; j < n; ++j)
    {
      require_index(parents[j] >= 0 && static_cast<std::size_t>(parents[j]) <= j,
                    "parents[" + std::to_string(j) + "] must be in [0, " + std::to_string(j) + "]");
      require(std::isfinite(masses[j]), "masses must be finite");
      require_finite(inertias[j], "inertias");
      const std::string name = "joint_" + std::to_string(j + 1);
      const pin::SE3 placement = se3(placements[j]);
      const pin::JointIndex parent = static_cast<pin::JointIndex>(parents[j]);
      Eigen::Vector3d axis = axes.row(j).transpose();
      if (kinds[j] == 3 || kinds[j] == 7)
      {
        require(axis.norm() > 0.0, "axes[" + std::to_string(j) + "] must be nonzero");
        axis.normalize();
      }
      pin::JointIndex id = 0;
      switch (kinds[j])
      {
      case 0: id = model_.addJoint(parent, pin::JointModelRX(), placement, name); break;
      case 1: id = model_.addJoint(parent, pin::JointModelRY(), placement, name); break;
      case 2: id = model_.addJoint(parent, pin::JointModelRZ(), placement, name); break;
      case 3:
        id = model_.addJoint(parent, pin::JointModelRevoluteUnaligned(axis), placement, name);
        break;
      case 4: id = model_.addJoint(parent, pin::JointModelPX(), placement, name); break;
      case 5: id = model_.addJoint(parent, pin::JointModelPY(), placement, name); break;
      case 6: id = model_.addJoint(parent, pin::JointModelPZ(), placement, name); break;
      case 7:
        id = model_.addJoint(parent, pin::JointModelPrismaticUnaligned(axis), placement, name);
        break;
      default:
        throw std::invalid_argument("kinds[" + std::to_string(j) + "] = " + std::to_string(kinds[j])
                                    + " is not a joint kind (0..7)");
      }
      model_.appendBodyToJoint(
        id, pin::Inertia(masses[j], Eigen::Vector3d(levers.row(j).transpose()), inertias[j]));
    }
    nv_ = static_cast<int>(model_.nv);
    require(armature.size() == nv_, "armature must have shape (nv,)");
    require_finite(armature, "armature");
    require_finite(gravity, "gravity");
    model_.armature = armature;
    model_.gravity.linear(gravity);
    std::vector<bool> seen(static_cast<std::size_t>(nv_), false);
    for (const int k : motor_idx_)
    {
      require_index(k >= 0 && k < nv_, "motor_idx entries must be in [0, nv)");
      require(!seen[static_cast<std::size_t>(k)], "motor_idx entries must be distinct");
      seen[static_cast<std::size_t>(k)] = true;
    }
    rebuild_datas();
    zero_ = Eigen::VectorXd::Zero(nv_);
    for (auto & s : stage_)
      s.setZero(3 * nv_);
  }

  // Declare the loop closure: the origins of two frames, given by their parent joint ids and
  // placements, coincide. Planar loop (x, y) with two passive joints; det_tolerance bounds
  // |det J_p| (units of J_p: m/rad) below which the configuration is a parallel singularity.
  void set_closure(
    int joint_a,
    const Eigen::Matrix4d & placement_a,
    int joint_b,
    const Eigen::Matrix4d & placement_b,
    const std::vector<int> & passive_idx,
    double det_tolerance)
  {
    const int nj = static_cast<int>(model_.njoints);
    require_index(joint_a >= 0 && joint_a < nj && joint_b >= 0 && joint_b < nj,
                  "closure joints must be in [0, njoints)");
    require(joint_a != joint_b, "the closure frames must be on different joints");
    require(passive_idx.size() == 2 && nv_ == static_cast<int>(motor_idx_.size()) + 2,
            "a closed robot needs exactly two passive joints (nv == n_motors + 2)");
    for (const int k : passive_idx)
    {
      require_index(k >= 0 && k < nv_, "passive_idx entries must be in [0, nv)");
      for (const int m : motor_idx_)
        require(k != m, "passive_idx and motor_idx must be disjoint");
    }
    require(passive_idx[0] != passive_idx[1], "passive_idx entries must be distinct");
    require(det_tolerance > 0.0 && std::isfinite(det_tolerance), "det_tolerance must be positive");
    const pin::SE3 pa = se3(placement_a), pb = se3(placement_b);
    std::lock_guard<std::mutex> lock(busy_);
    joint_a_ = static_cast<pin::JointIndex>(joint_a);
    joint_b_ = static_cast<pin::JointIndex>(joint_b);
    place_a_ = pa;
    place_b_ = pb;
    p0_ = passive_idx[0];
    p1_ = passive_idx[1];
    det_tolerance_ = det_tolerance;
    // The closure frames as model frames too (for getFrameJacobianTimeVariation); a second
    // call moves them.
    const pin::Frame fa("closure_a", joint_a_, place_a_, pin::OP_FRAME);
    const pin::Frame fb("closure_b", joint_b_, place_b_, pin::OP_FRAME);
    if (!closed_)
    {
      frame_a_ = model_.addFrame(fa);
      frame_b_ = model_.addFrame(fb);
    }
    else
    {
      model_.frames[frame_a_] = fa;
      model_.frames[frame_b_] = fb;
    }
    cmodels_.assign(1, pin::RigidConstraintModel(
                         pin::CONTACT_3D, model_, joint_a_, place_a_, joint_b_, place_b_, LWA));
    closed_ = true;
    rebuild_datas();
    have_q_ = false;
    forget();
  }

  // ----------------------------------------------------------------- configuration
  // Closed robot: Newton on the passive angles from the full guess (its motor entries are
  // kept). Serial robot: store the guess.
  void close(const Eigen::VectorXd & guess)
  {
    require(guess.size() == nv_, "guess must have shape (nv,)");
    require_finite(guess, "guess");
    check_motors();
    have_q_ = false;
    forget();
    if (!closed_)
    {
      q_ = guess;
      have_q_ = true;
      return;
    }
    Eigen::VectorXd q = guess;
    double res = std::numeric_limits<double>::quiet_NaN();
    for (int it = 0; it < settings_.closure_max_iterations; ++it)
    {
      // One crba pass (WORLD convention) also leaves the joint placements and Jacobians
      // in data_, so at the solution the mass matrix is known too.
      pin::crba(model_, data_, q, pin::Convention::WORLD);
      const Eigen::Vector3d r = closure_terms(data_, ja_, jb_, jc_);
      res = r.norm();
      if (res <= settings_.closure_tolerance)
      {
        q_ = q;
        have_q_ = have_jc_ = true;
        store_mass_matrix();
        return;
      }
      if (!std::isfinite(res))
        break;
      const Eigen::Matrix2d jp = passive_block(jc_);
      const double det = jp.determinant();
      if (!(std::abs(det) >= det_tolerance_))
        throw SingularFailure("parallel singularity: |det J_p| < det_tolerance", det);
      newton_update(jp, det, r, q);
    }
    throw ClosureFailure("the closure Newton iterations did not converge", res);
  }

  // The current configuration as given (the simulator's state), no solve.
  void set_configuration(const Eigen::VectorXd & q_full)
  {
    require(q_full.size() == nv_, "q_full must have shape (nv,)");
    require_finite(q_full, "q_full");
    check_motors();
    forget();
    q_ = q_full;
    have_q_ = true;
  }

  Eigen::VectorXd configuration() const
  {
    require_configuration();
    return q_;
  }

  // ----------------------------------------------------------------- motor terms
  Eigen::MatrixXd null_space()
  {
    compute_s();
    return s_;
  }

  Eigen::MatrixXd mass_matrix()
  {
    compute_h();
    return h_;
  }

  Eigen::VectorXd bias_forces(const Eigen::VectorXd & v)
  {
    check_motor_vector(v, "v");
    compute_s();
    return bias(v);
  }

  // a = H^-1 (tau - bias) [rad/s^2 or m/s^2].
  Eigen::VectorXd forward_dynamics(const Eigen::VectorXd & v, const Eigen::VectorXd & tau)
  {
    check_motor_vector(v, "v");
    check_motor_vector(tau, "tau");
    compute_h();
    if (llt_.info() != Eigen::Success)
      throw SingularFailure("mass matrix is not positive definite", h_.determinant());
    return llt_.solve(tau - bias(v));
  }

  // tau = H a + bias [N m or N].
  Eigen::VectorXd inverse_dynamics(const Eigen::VectorXd & v, const Eigen::VectorXd & a)
  {
    check_motor_vector(v, "v");
    check_motor_vector(a, "a");
    compute_h();
    return h_ * a + bias(v);
  }

  // (H, bias, J, J_dot): J = top two rows of frame a's Jacobian (LOCAL_WORLD_ALIGNED) times S,
  // J_dot = dJ_a S + J_a S_dot, the endpoint being closure frame a. J, J_dot: None if serial.
  py::tuple motor_dynamics(const Eigen::VectorXd & v)
  {
    check_motor_vector(v, "v");
    compute_h();
    const Eigen::VectorXd b = bias(v);  // leaves vtree_ = S v
    if (!closed_)
      return py::make_tuple(h_, b, py::none(), py::none());
    pin::computeJointJacobiansTimeVariation(model_, data_, q_, vtree_);
    dja_.setZero(6, nv_);
    djb_.setZero(6, nv_);
    pin::getFrameJacobianTimeVariation(model_, data_, frame_a_, LWA, dja_);
    pin::getFrameJacobianTimeVariation(model_, data_, frame_b_, LWA, djb_);
    const Matrix2x djc_s = (dja_.topRows<2>() - djb_.topRows<2>()) * s_;
    Eigen::MatrixXd s_dot = Eigen::MatrixXd::Zero(nv_, n_motors());
    const Eigen::MatrixXd sp_dot = -jp_inv_ * djc_s;
    s_dot.row(p0_) = sp_dot.row(0);
    s_dot.row(p1_) = sp_dot.row(1);
    const Eigen::MatrixXd jac = ja_.topRows<2>() * s_;
    const Eigen::MatrixXd jac_dot = dja_.topRows<2>() * s_ + ja_.topRows<2>() * s_dot;
    return py::make_tuple(h_, b, jac, jac_dot);
  }

  // ----------------------------------------------------------------- tree terms
  // At a given tree state, for load-time checks and tests (do not touch the motor cache).
  Eigen::MatrixXd tree_mass_matrix(const Eigen::VectorXd & q)
  {
    require(q.size() == nv_, "q must have shape (nv,)");
    std::lock_guard<std::mutex> lock(busy_);
    pin::crba(model_, cdata_, q, pin::Convention::WORLD);
    Eigen::MatrixXd m = cdata_.M;
    m.triangularView<Eigen::StrictlyLower>() = m.transpose().triangularView<Eigen::StrictlyLower>();
    return m;
  }

  Eigen::VectorXd tree_rnea(const Eigen::VectorXd & q, const Eigen::VectorXd & v, const Eigen::VectorXd & a)
  {
    require(q.size() == nv_ && v.size() == nv_ && a.size() == nv_, "q, v, a must have shape (nv,)");
    std::lock_guard<std::mutex> lock(busy_);
    return pin::rnea(model_, cdata_, q, v, a);
  }

  Eigen::VectorXd constraint_dynamics(
    const Eigen::VectorXd & q, const Eigen::VectorXd & v, const Eigen::VectorXd & tau)
  {
    require(q.size() == nv_ && v.size() == nv_ && tau.size() == nv_, "q, v, tau must have shape (nv,)");
    std::lock_guard<std::mutex> lock(busy_);
    return pin::constraintDynamics(model_, cdata_, q, v, tau, cmodels_, cdatas_, prox_);
  }

  // ----------------------------------------------------------------- simulation
  // RK4 steps start .. start + n_steps - 1 with the tree torque tau held: row i of states
  // (N, 2 nv) is the state (q, v) at step i, row i of tips (N, 6) the two closure frames'
  // positions there. Returns (status, number of valid samples).
  std::pair<int, int> hold(
    py::array states, py::array tips, int start, int n_steps, const InArray & tau, double h,
    double max_speed2)
  {
    require_index(n_steps >= 0, "n_steps must be >= 0");
    Eigen::Map<RowMatrix> st = writable(states, "states");
    Eigen::Map<RowMatrix> tp = writable(tips, "tips");
    check_run(st, tp, start, static_cast<long long>(start) + n_steps, h, max_speed2);
    const Eigen::Map<const Eigen::VectorXd> t = vector_in(tau, nv_, "tau");
    py::gil_scoped_release release;
    std::lock_guard<std::mutex> lock(busy_);
    tau_ = t;
    Eigen::VectorXd y = st.row(start).transpose();
    for (int i = start; i < start + n_steps; ++i)
    {
      const int status = checked_step(y, st, tp, i, h, max_speed2);
      if (status != OK)
        return {status, status == PROJECTION ? i : i + 1};
    }
    return {OK, start + n_steps};
  }

  // The same over steps start .. stop - 1 with the affine law
  // tau_i = clamp(offsets[i] - gain y_i, -lim, lim) sampled every `every` steps from start
  // (tree torques; lim may be inf).
  std::pair<int, int> run_law(
    py::array states, py::array tips, int start, int stop, const InArray & offsets,
    const InArray & gain, const InArray & lim, int every, double h, double max_speed2)
  {
    Eigen::Map<RowMatrix> st = writable(states, "states");
    Eigen::Map<RowMatrix> tp = writable(tips, "tips");
    check_run(st, tp, start, stop, h, max_speed2);
    const Eigen::Map<const RowMatrix> off = matrix_in(offsets, "offsets");
    const Eigen::Map<const RowMatrix> k = matrix_in(gain, "gain");
    const Eigen::Map<const Eigen::VectorXd> l = vector_in(lim, nv_, "lim");
    require(off.rows() >= stop && off.cols() == nv_, "offsets must have shape (>= stop, nv)");
    require(k.rows() == nv_ && k.cols() == 2 * nv_, "gain must have shape (nv, 2 nv)");
    require((l.array() >= 0.0).all(), "lim must be >= 0 (inf for no limit)");
    require(every >= 1, "every must be >= 1");
    py::gil_scoped_release release;
    std::lock_guard<std::mutex> lock(busy_);
    Eigen::VectorXd y = st.row(start).transpose();
    for (int i = start; i < stop; ++i)
    {
      if ((i - start) % every == 0)
      {
        tau_ = off.row(i).transpose();
        tau_.noalias() -= k * y;
        tau_ = tau_.cwiseMax(-l).cwiseMin(l);
      }
      const int status = checked_step(y, st, tp, i, h, max_speed2);
      if (status != OK)
        return {status, status == PROJECTION ? i : i + 1};
    }
    return {OK, stop};
  }

private:
  int n_motors() const { return static_cast<int>(motor_idx_.size()); }

  void rebuild_datas()
  {
    data_ = Data(model_);
    cdata_ = Data(model_);
    cdatas_.clear();
    for (const auto & cm : cmodels_)
      cdatas_.push_back(pin::RigidConstraintData(cm));
    pin::initConstraintDynamics(model_, cdata_, cmodels_, cdatas_);
  }

  void forget() { have_jc_ = have_m_ = have_s_ = have_h_ = false; }

  void require_configuration() const
  {
    if (!have_q_)
      throw std::logic_error("no current configuration: call close() or set_configuration()");
  }

  // A serial robot's motors are all its joints (S is a permutation of the identity).
  void check_motors() const
  {
    require(closed_ || n_motors() == nv_, "a serial robot needs every joint in motor_idx");
  }

  void check_motor_vector(const Eigen::VectorXd & x, const char * name) const
  {
    require(x.size() == n_motors(), std::string(name) + " must have shape (n_motors,)");
  }

  Eigen::Matrix2d passive_block(const Matrix2x & jc) const
  {
    Eigen::Matrix2d jp;
    jp << jc(0, p0_), jc(0, p1_), jc(1, p0_), jc(1, p1_);
    return jp;
  }

  // q_p -= J_p^-1 r[:2] (2 x 2 inverse written out).
  void newton_update(const Eigen::Matrix2d & jp, double det, const Eigen::Vector3d & r, Eigen::VectorXd & q) const
  {
    q[p0_] -= (jp(1, 1) * r[0] - jp(0, 1) * r[1]) / det;
    q[p1_] -= (jp(0, 0) * r[1] - jp(1, 0) * r[0]) / det;
  }

  // Closure residual p_a - p_b [m], the frames' Jacobians (LOCAL_WORLD_ALIGNED) and the planar
  // closure Jacobian jc = top two rows of ja - jb, after a pass that left d.oMi and d.J
  // (computeJointJacobians or crba WORLD).
  Eigen::Vector3d closure_terms(Data & d, Matrix6x & ja, Matrix6x & jb, Matrix2x & jc) const
  {
    ja.setZero(6, nv_);
    jb.setZero(6, nv_);
    pin::getFrameJacobian(model_, d, joint_a_, place_a_, LWA, ja);
    pin::getFrameJacobian(model_, d, joint_b_, place_b_, LWA, jb);
    jc = ja.topRows<2>() - jb.topRows<2>();
    return d.oMi[joint_a_].act(place_a_.translation()) - d.oMi[joint_b_].act(place_b_.translation());
  }

  void store_mass_matrix()
  {
    m_ = data_.M;
    m_.triangularView<Eigen::StrictlyLower>() = m_.transpose().triangularView<Eigen::StrictlyLower>();
    have_m_ = true;
  }

  // S (nv x n): motor rows from motor_idx; closed: passive rows -J_p^-1 J_a_m, and J_p^-1.
  void compute_s()
  {
    require_configuration();
    if (have_s_)
      return;
    s_.setZero(nv_, n_motors());
    for (int k = 0; k < n_motors(); ++k)
      s_(motor_idx_[static_cast<std::size_t>(k)], k) = 1.0;
    if (closed_)
    {
      if (!have_jc_)
      {
        pin::computeJointJacobians(model_, data_, q_);
        closure_terms(data_, ja_, jb_, jc_);
        have_jc_ = true;
      }
      const Eigen::Matrix2d jp = passive_block(jc_);
      const double det = jp.determinant();
      if (!(std::abs(det) >= det_tolerance_))
        throw SingularFailure("parallel singularity: |det J_p| < det_tolerance", det);
      jp_inv_ << jp(1, 1) / det, -jp(0, 1) / det, -jp(1, 0) / det, jp(0, 0) / det;
      Matrix2x ja_m(2, n_motors());
      for (int k = 0; k < n_motors(); ++k)
        ja_m.col(k) = jc_.col(motor_idx_[static_cast<std::size_t>(k)]);
      const Matrix2x sp = -jp_inv_ * ja_m;
      s_.row(p0_) = sp.row(0);
      s_.row(p1_) = sp.row(1);
    }
    have_s_ = true;
  }

  void compute_m()
  {
    require_configuration();
    if (have_m_)
      return;
    pin::crba(model_, data_, q_, pin::Convention::WORLD);
    store_mass_matrix();
  }

  // H = S^T M S and its Cholesky factorisation.
  void compute_h()
  {
    if (have_h_)
      return;
    compute_s();
    compute_m();
    h_.noalias() = s_.transpose() * m_ * s_;
    llt_.compute(h_);
    have_h_ = true;
  }

  // S^T rnea(q, S v, S_dot v) at the current configuration (S known). One rnea pass with zero
  // accelerations gives rnea(q, S v, 0) and the frames' classical accelerations, hence
  // J_c_dot S v and the passive accelerations a_0 = S_dot v; rnea is affine in a: + M a_0.
  Eigen::VectorXd bias(const Eigen::VectorXd & v)
  {
    compute_m();
    vtree_.noalias() = s_ * v;
    t_ = pin::rnea(model_, data_, q_, vtree_, zero_);
    if (closed_)
    {
      // rnea fills only the accelerations with gravity (a_gf, the base accelerating at -g):
      // a uniform field adds the same classical acceleration to both frames, so their
      // difference is the one without gravity.
      for (pin::JointIndex i = 1; i < static_cast<pin::JointIndex>(model_.njoints); ++i)
        data_.a[i] = data_.a_gf[i];
      const Eigen::Vector3d d =
        pin::getFrameClassicalAcceleration(model_, data_, joint_a_, place_a_, LWA).linear()
        - pin::getFrameClassicalAcceleration(model_, data_, joint_b_, place_b_, LWA).linear();
      const Eigen::Vector2d ap = -jp_inv_ * d.head<2>();
      t_.noalias() += m_.col(p0_) * ap[0];
      t_.noalias() += m_.col(p1_) * ap[1];
    }
    return s_.transpose() * t_;
  }

  // ----------------------------------------------------------------- integration
  void check_run(
    const Eigen::Map<RowMatrix> & st, const Eigen::Map<RowMatrix> & tp, long long start,
    long long stop, double h, double max_speed2) const
  {
    const Eigen::Index n = st.rows();
    require(st.cols() == 2 * nv_, "states must have shape (N, 2 nv)");
    require(tp.cols() == 6 && (!closed_ || tp.rows() >= n), "tips must have shape (>= N, 6)");
    require_index(start >= 0 && start <= stop && stop <= n - 1,
                  "steps " + std::to_string(start) + " .. " + std::to_string(stop)
                    + " out of range for " + std::to_string(n) + " samples");
    require(h > 0.0 && std::isfinite(h), "h must be positive and finite");
    require(max_speed2 > 0.0, "max_speed2 must be positive");
  }

  // step() from sample i, then store sample i + 1 and check its speed.
  int checked_step(
    Eigen::VectorXd & y, Eigen::Map<RowMatrix> & st, Eigen::Map<RowMatrix> & tp, int i, double h,
    double max_speed2)
  {
    if (!step(y, st, tp, i, h))
      return PROJECTION;
    st.row(i + 1) = y.transpose();
    const double vv = y.tail(nv_).squaredNorm();
    if (!(vv < max_speed2))
      return std::isfinite(vv) ? SPEED : NON_FINITE;
    return OK;
  }

  // Stage input s = (q, v) -> s's last nv entries = constraintDynamics(q, v, tau).
  void evaluate(Eigen::VectorXd & s)
  {
    s.tail(nv_) = pin::constraintDynamics(
      model_, cdata_, s.head(nv_), s.segment(nv_, nv_), tau_, cmodels_, cdatas_, prox_);
  }

  // One RK4 step of y = (q, v) in place from sample i. Stage 0 also places the closure frames;
  // past projection_threshold the state is projected (and written back to states[i]) first.
  bool step(Eigen::VectorXd & y, Eigen::Map<RowMatrix> & st, Eigen::Map<RowMatrix> & tp, int i, double h)
  {
    const int n2 = 2 * nv_;
    Eigen::VectorXd & s0 = stage_[0];
    s0.head(n2) = y;
    evaluate(s0);
    if (closed_)
    {
      const pin::RigidConstraintData & cd = cdatas_[0];
      if ((cd.oMc1.translation() - cd.oMc2.translation()).norm() > settings_.projection_threshold)
      {
        if (!project(y))
          return false;
        st.row(i) = y.transpose();
        s0.head(n2) = y;
        evaluate(s0);
      }
      tp.row(i).head<3>() = cd.oMc1.translation().transpose();
      tp.row(i).tail<3>() = cd.oMc2.translation().transpose();
    }
    // Stage j input: y + c_j k_{j-1}, k = (v, a) = stage.tail(2 nv); the update is written
    // as NumPy evaluates y + (h/6) * (k0 + 2*k1 + 2*k2 + k3).
    const double c[3] = {0.5 * h, 0.5 * h, h};
    for (int j = 1; j < 4; ++j)
    {
      stage_[j].head(n2) = y + c[j - 1] * stage_[j - 1].tail(n2);
      evaluate(stage_[j]);
    }
    y += (h / 6.0)
         * (((stage_[0].tail(n2) + 2.0 * stage_[1].tail(n2)) + 2.0 * stage_[2].tail(n2))
            + stage_[3].tail(n2));
    return true;
  }

  // Newton on the passive angles from the current ones (on cdata_), then the passive speeds
  // v_p = -J_p^-1 J_a_m v_m. False on a non-finite residual, an exactly singular J_p or no
  // convergence in projection_max_iterations residual evaluations.
  bool project(Eigen::VectorXd & y)
  {
    qw_ = y.head(nv_);
    Eigen::Matrix2d jp;
    double det = 0.0;
    bool converged = false;
    for (int it = 0; it < settings_.projection_max_iterations; ++it)
    {
      pin::computeJointJacobians(model_, cdata_, qw_);
      const Eigen::Vector3d r = closure_terms(cdata_, pja_, pjb_, pjc_);
      jp = passive_block(pjc_);
      det = jp.determinant();
      if (!std::isfinite(r.norm()) || !(std::abs(det) >= std::numeric_limits<double>::min()))
        return false;
      if (r.norm() <= settings_.projection_tolerance)
      {
        converged = true;
        break;
      }
      newton_update(jp, det, r, qw_);
    }
    if (!converged)
      return false;
    Eigen::Vector2d w = Eigen::Vector2d::Zero();  // J_a_m v_m
    for (const int m : motor_idx_)
      w += pjc_.col(m) * y[nv_ + m];
    y.head(nv_) = qw_;
    y[nv_ + p0_] = -(jp(1, 1) * w[0] - jp(0, 1) * w[1]) / det;
    y[nv_ + p1_] = -(jp(0, 0) * w[1] - jp(1, 0) * w[0]) / det;
    return true;
  }

  // Model, datas (data_: motor terms; cdata_: tree terms and stepping, guarded by busy_).
  Model model_;
  Data data_, cdata_;
  ConstraintModels cmodels_;
  ConstraintDatas cdatas_;
  Settings settings_;
  pin::ProximalSettings prox_;
  std::mutex busy_;  // stepping runs without the GIL: one user of cdata_ and the model at a time
  int nv_ = 0;
  std::vector<int> motor_idx_;
  // Closure.
  bool closed_ = false;
  int p0_ = 0, p1_ = 0;
  pin::JointIndex joint_a_ = 0, joint_b_ = 0;
  pin::FrameIndex frame_a_ = 0, frame_b_ = 0;
  pin::SE3 place_a_ = pin::SE3::Identity(), place_b_ = pin::SE3::Identity();
  double det_tolerance_ = 0.0;
  // Current configuration and its cached terms.
  bool have_q_ = false, have_jc_ = false, have_m_ = false, have_s_ = false, have_h_ = false;
  Eigen::VectorXd q_, zero_, vtree_, t_;
  Eigen::MatrixXd m_, s_, h_;
  Eigen::LLT<Eigen::MatrixXd> llt_;
  Matrix6x ja_, jb_, dja_, djb_;
  Matrix2x jc_;
  Eigen::Matrix2d jp_inv_ = Eigen::Matrix2d::Zero();
  // Stepping work: stages (q, v, a), held torque, projection Jacobians.
  Eigen::VectorXd stage_[4], tau_, qw_;
  Matrix6x pja_, pjb_;
  Matrix2x pjc_;
};

// ------------------------------------------------------------------------- module
PYBIND11_MODULE(_engine, m)
{
  m.doc() = "Compiled engine of pinfivebar on Pinocchio's C++ algorithms (internal).";
  m.attr("OK") = static_cast<int>(OK);
  m.attr("SPEED") = static_cast<int>(SPEED);
  m.attr("NON_FINITE") = static_cast<int>(NON_FINITE);
  m.attr("PROJECTION") = static_cast<int>(PROJECTION);

  // ClosureFailure(message, residual) and SingularFailure(message, det), Exception subclasses.
  PYBIND11_CONSTINIT static py::gil_safe_call_once_and_store<py::object> closure_type, singular_type;
  closure_type.call_once_and_store_result(
    [&]() { return py::object(py::exception<ClosureFailure>(m, "ClosureFailure", PyExc_Exception)); });
  singular_type.call_once_and_store_result(
    [&]() { return py::object(py::exception<SingularFailure>(m, "SingularFailure", PyExc_Exception)); });
  py::register_exception_translator([](std::exception_ptr p) {
    auto raise = [](const py::object & type, const ValuedFailure & e) {
      PyErr_SetObject(type.ptr(), py::make_tuple(e.what(), e.value).ptr());
    };
    try
    {
      if (p)
        std::rethrow_exception(p);
    }
    catch (const ClosureFailure & e)
    {
      raise(closure_type.get_stored(), e);
    }
    catch (const SingularFailure & e)
    {
      raise(singular_type.get_stored(), e);
    }
  });

  py::class_<Settings>(m, "Settings", "Tolerances and iteration counts of the engine.")
    .def(py::init([](double closure_tolerance, int closure_max_iterations, double projection_threshold,
                     double projection_tolerance, int projection_max_iterations,
                     double prox_absolute_accuracy, double prox_relative_accuracy, double prox_mu,
                     int prox_max_iterations) {
           const Settings s{closure_tolerance, closure_max_iterations, projection_threshold,
                            projection_tolerance, projection_max_iterations, prox_absolute_accuracy,
                            prox_relative_accuracy, prox_mu, prox_max_iterations};
           s.validate();
           return s;
         }),
         py::kw_only(), py::arg("closure_tolerance"), py::arg("closure_max_iterations"),
         py::arg("projection_threshold"), py::arg("projection_tolerance"),
         py::arg("projection_max_iterations"), py::arg("prox_absolute_accuracy"),
         py::arg("prox_relative_accuracy"), py::arg("prox_mu"), py::arg("prox_max_iterations"))
    .def_readonly("closure_tolerance", &Settings::closure_tolerance)
    .def_readonly("closure_max_iterations", &Settings::closure_max_iterations)
    .def_readonly("projection_threshold", &Settings::projection_threshold)
    .def_readonly("projection_tolerance", &Settings::projection_tolerance)
    .def_readonly("projection_max_iterations", &Settings::projection_max_iterations)
    .def_readonly("prox_absolute_accuracy", &Settings::prox_absolute_accuracy)
    .def_readonly("prox_relative_accuracy", &Settings::prox_relative_accuracy)
    .def_readonly("prox_mu", &Settings::prox_mu)
    .def_readonly("prox_max_iterations", &Settings::prox_max_iterations);

  py::class_<Engine>(m, "Engine", "The robot's tree rebuilt in C++ (see the module source).")
    .def(py::init<const std::vector<int> &, const std::vector<int> &, const RowMatrix &,
                  const std::vector<Eigen::Matrix4d> &, const std::vector<double> &,
                  const RowMatrix &, const std::vector<Eigen::Matrix3d> &,
                  const Eigen::VectorXd &, const Eigen::Vector3d &, const std::vector<int> &,
                  const Settings &>(),
         py::arg("parents"), py::arg("kinds"), py::arg("axes"), py::arg("placements"),
         py::arg("masses"), py::arg("levers"), py::arg("inertias"), py::arg("armature"),
         py::arg("gravity"), py::arg("motor_idx"), py::arg("settings"))
    .def("set_closure", &Engine::set_closure, py::arg("joint_a"), py::arg("placement_a"),
         py::arg("joint_b"), py::arg("placement_b"), py::arg("passive_idx"), py::arg("det_tolerance"))
    .def("close", &Engine::close, py::arg("guess"))
    .def("set_configuration", &Engine::set_configuration, py::arg("q_full"))
    .def("configuration", &Engine::configuration)
    .def("null_space", &Engine::null_space)
    .def("mass_matrix", &Engine::mass_matrix)
    .def("bias_forces", &Engine::bias_forces, py::arg("v"))
    .def("forward_dynamics", &Engine::forward_dynamics, py::arg("v"), py::arg("tau"))
    .def("inverse_dynamics", &Engine::inverse_dynamics, py::arg("v"), py::arg("a"))
    .def("motor_dynamics", &Engine::motor_dynamics, py::arg("v"))
    .def("tree_mass_matrix", &Engine::tree_mass_matrix, py::arg("q"))
    .def("tree_rnea", &Engine::tree_rnea, py::arg("q"), py::arg("v"), py::arg("a"))
    .def("constraint_dynamics", &Engine::constraint_dynamics, py::arg("q"), py::arg("v"), py::arg("tau"))
    .def("hold", &Engine::hold, py::arg("states"), py::arg("tips"), py::arg("start"),
         py::arg("n_steps"), py::arg("tau"), py::arg("h"), py::arg("max_speed2"))
    .def("run_law", &Engine::run_law, py::arg("states"), py::arg("tips"), py::arg("start"),
         py::arg("stop"), py::arg("offsets"), py::arg("gain"), py::arg("lim"), py::arg("every"),
         py::arg("h"), py::arg("max_speed2"));
}
