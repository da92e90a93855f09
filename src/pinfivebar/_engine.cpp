// Compiled hot paths of pinfivebar, on Pinocchio's C++ algorithms.
//
// The Python package builds a Pinocchio model of the robot's tree from its URDF; this
// module rebuilds the same tree in C++ from the numbers of that model (joint axes,
// placements, inertias, armature, gravity, the two closure frames) and runs, with
// Pinocchio's header-only templates and no Python in between:
//
//   - the closed tree configuration at given motor angles (closed-form start, Newton on
//     the passive columns of the closure Jacobian), S = d q_tree / d q_motor, and the
//     motor-coordinate terms H = S^T M S (crba), bias = S^T rnea(q, S v, S_dot v) and
//     a = H^-1 (tau - bias) -- the same steps as pinfivebar.robot.Robot;
//   - fixed-step RK4 on pinocchio::constraintDynamics in tree coordinates, with a torque
//     held over a number of steps or an affine state-feedback law sampled every few
//     steps, recording states and closure-frame positions, watching the speed and
//     projecting the state back onto the loop -- the same steps as
//     pinfivebar.simulation._integrate.
//
// Failures (loop that cannot close, parallel singularity) raise RuntimeError; the
// Python side then re-runs its own implementation, which raises the package's error
// with the full message.

#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include <pybind11/eigen.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <pinocchio/multibody.hpp>
#include <pinocchio/algorithm/constrained-dynamics.hpp>
#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/jacobian.hpp>
#include <pinocchio/algorithm/kinematics.hpp>
#include <pinocchio/algorithm/rnea.hpp>

namespace py = pybind11;
namespace pin = pinocchio;

using RowMatrix = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
using ConstraintModels =
  std::vector<pin::RigidConstraintModel, Eigen::aligned_allocator<pin::RigidConstraintModel>>;
using ConstraintDatas =
  std::vector<pin::RigidConstraintData, Eigen::aligned_allocator<pin::RigidConstraintData>>;

namespace
{
  constexpr pin::ReferenceFrame LWA = pin::LOCAL_WORLD_ALIGNED;

  // Integration outcome codes, read by pinfivebar.simulation.
  enum Status : int
  {
    OK = 0,
    SPEED = 1,       // a motor speed exceeded the bound
    NON_FINITE = 2,  // the state became NaN or infinite
    PROJECTION = 3,  // the state could not be projected back onto the loop
  };

  // Planar parameters of one leg (see pinfivebar.robot._Leg).
  struct Leg
  {
    double mx, my, proximal, distal, motor_sign, passive_sign, proximal_offset, distal_offset;
  };

  double wrap(double angle) { return std::atan2(std::sin(angle), std::cos(angle)); }

  pin::SE3 se3(const Eigen::Matrix4d & h)
  {
    return pin::SE3(Eigen::Matrix3d(h.topLeftCorner<3, 3>()), Eigen::Vector3d(h.topRightCorner<3, 1>()));
  }
} // namespace

class Engine
{
public:
  // kinds[j]: 0, 1, 2 for a revolute joint about x, y, z of its frame, 3 for any other
  // axis (axes[j]); parents[j] is the parent of joint j + 1 (0 is the universe).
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
    const std::vector<int> & motor_idx)
  : motor_idx_(motor_idx)
  {
    const std::size_t n = parents.size();
    if (kinds.size() != n || placements.size() != n || masses.size() != n || inertias.size() != n
        || static_cast<std::size_t>(axes.rows()) != n || static_cast<std::size_t>(levers.rows()) != n)
      throw std::invalid_argument("joint arrays of different lengths");
    for (std::size_t j = 0; j < n; ++j)
    {
      const std::string name = "joint_" + std::to_string(j + 1);
      const pin::SE3 placement = se3(placements[j]);
      pin::JointIndex id;
      switch (kinds[j])
      {
      case 0:
        id = model_.addJoint(parents[j], pin::JointModelRX(), placement, name);
        break;
      case 1:
        id = model_.addJoint(parents[j], pin::JointModelRY(), placement, name);
        break;
      case 2:
        id = model_.addJoint(parents[j], pin::JointModelRZ(), placement, name);
        break;
      default:
        id = model_.addJoint(
          parents[j], pin::JointModelRevoluteUnaligned(Eigen::Vector3d(axes.row(j).transpose())),
          placement, name);
      }
      model_.appendBodyToJoint(
        id, pin::Inertia(masses[j], Eigen::Vector3d(levers.row(j).transpose()), inertias[j]));
    }
    if (armature.size() != model_.nv)
      throw std::invalid_argument("armature must have one entry per joint");
    model_.armature = armature;
    model_.gravity.linear(gravity);
    data_ = pin::Data(model_);
    cdata_ = pin::Data(model_);
    pin::initConstraintDynamics(model_, cdata_, cmodels_, cdatas_);
    zero_ = Eigen::VectorXd::Zero(model_.nv);
    vtree_ = zero_;
    for (int k = 0; k < 4; ++k)
      stage_[k].setZero(3 * model_.nv);
    j_.setZero(6, model_.nv);
    jb_.setZero(6, model_.nv);
  }

  // Declare the loop closure: the origins of two frames given by their parent joints and
  // placements coincide; legs (2, 8) holds the rows of pinfivebar.robot._Leg.
  void set_closure(
    int joint_a,
    const Eigen::Matrix4d & placement_a,
    int joint_b,
    const Eigen::Matrix4d & placement_b,
    const std::vector<int> & passive_idx,
    const RowMatrix & legs,
    double assembly_sign,
    double length_scale,
    double det_tolerance,
    double closure_tolerance)
  {
    if (model_.nv != 4 || motor_idx_.size() != 2 || passive_idx.size() != 2 || legs.rows() != 2
        || legs.cols() != 8)
      throw std::invalid_argument("a closed robot must be a planar five-bar");
    closed_ = true;
    joint_a_ = joint_a;
    joint_b_ = joint_b;
    place_a_ = se3(placement_a);
    place_b_ = se3(placement_b);
    passive_idx_ = passive_idx;
    for (int k = 0; k < 2; ++k)
      legs_[k] = Leg{legs(k, 0), legs(k, 1), legs(k, 2), legs(k, 3),
                     legs(k, 4), legs(k, 5), legs(k, 6), legs(k, 7)};
    sigma_ = assembly_sign;
    length_scale_ = length_scale;
    det_tolerance_ = det_tolerance;
    closure_tolerance_ = closure_tolerance;
    // The two closure frames as model frames, for their Jacobians' time variation.
    frame_a_ = model_.addFrame(pin::Frame("closure_a", joint_a_, place_a_, pin::OP_FRAME));
    frame_b_ = model_.addFrame(pin::Frame("closure_b", joint_b_, place_b_, pin::OP_FRAME));
    data_ = pin::Data(model_);
    cdata_ = pin::Data(model_);
    dja_.setZero(6, model_.nv);
    djb_.setZero(6, model_.nv);
    cmodels_.clear();
    cdatas_.clear();
    cmodels_.push_back(pin::RigidConstraintModel(
      pin::CONTACT_3D, model_, joint_a_, place_a_, joint_b_, place_b_, LWA));
    cdatas_.push_back(pin::RigidConstraintData(cmodels_[0]));
    pin::initConstraintDynamics(model_, cdata_, cmodels_, cdatas_);
    forget();
  }

  // ----------------------------------------------------------------- per-call terms
  // Motor angles q0, q1 [rad], speeds v0, v1 [rad/s], torques t0, t1 [N m] as floats: the
  // Python side has them as floats already, and floats cross cheaper than arrays.
  py::array_t<double> full_configuration(double q0, double q1)
  {
    close(q0, q1);
    return vector_out(qfull_.data(), model_.nq);
  }

  // The cache of the last motor angles; q_full is used as it is (the simulator's state).
  void remember(double q0, double q1, const Eigen::VectorXd & q_full)
  {
    if (q_full.size() != model_.nv)
      throw std::invalid_argument("q_full has the wrong size");
    forget();
    qkey_ << q0, q1;
    qfull_ = q_full;
    have_q_ = true;
  }

  void forget() { have_q_ = have_jc_ = have_m_ = have_s_ = have_h_ = false; }

  py::array_t<double> mass_matrix(double q0, double q1)
  {
    close(q0, q1);
    mass();
    return matrix_out(h_);
  }

  py::array_t<double> bias_forces(double q0, double q1, double v0, double v1)
  {
    close(q0, q1);
    null_space();
    const Eigen::Vector2d b = bias(Eigen::Vector2d(v0, v1));
    return vector_out(b.data(), 2);
  }

  py::array_t<double> forward_dynamics(
    double q0, double q1, double v0, double v1, double t0, double t1)
  {
    close(q0, q1);
    mass();
    const Eigen::Vector2d r = Eigen::Vector2d(t0, t1) - bias(Eigen::Vector2d(v0, v1));
    const double det = h_(0, 0) * h_(1, 1) - h_(0, 1) * h_(1, 0);
    if (!(det > 0.0))
      throw std::runtime_error("mass matrix is not positive definite");
    const double a[2] = {(h_(1, 1) * r[0] - h_(0, 1) * r[1]) / det,
                         (h_(0, 0) * r[1] - h_(1, 0) * r[0]) / det};
    return vector_out(a, 2);
  }

  py::array_t<double> inverse_dynamics(
    double q0, double q1, double v0, double v1, double a0, double a1)
  {
    close(q0, q1);
    mass();
    const Eigen::Vector2d t = h_ * Eigen::Vector2d(a0, a1) + bias(Eigen::Vector2d(v0, v1));
    return vector_out(t.data(), 2);
  }

  // H, bias, endpoint Jacobian J = J_a S and its time derivative J_a_dot S + J_a S_dot
  // (pinfivebar.robot.Robot.motor_dynamics).
  py::tuple motor_dynamics(double q0, double q1, double v0, double v1)
  {
    close(q0, q1);
    mass();
    const Eigen::Vector2d b = bias(Eigen::Vector2d(v0, v1));  // leaves vtree_ = S v
    pin::computeJointJacobiansTimeVariation(model_, data_, qfull_, vtree_);
    dja_.setZero();
    djb_.setZero();
    pin::getFrameJacobianTimeVariation(model_, data_, frame_a_, LWA, dja_);
    pin::getFrameJacobianTimeVariation(model_, data_, frame_b_, LWA, djb_);
    const Eigen::Matrix<double, 2, Eigen::Dynamic> djc = dja_.topRows<2>() - djb_.topRows<2>();
    const Eigen::Matrix2d sp_dot = -jp_inv_ * (djc * s_);
    Eigen::MatrixXd s_dot = Eigen::MatrixXd::Zero(model_.nv, 2);
    s_dot.row(passive_idx_[0]) = sp_dot.row(0);
    s_dot.row(passive_idx_[1]) = sp_dot.row(1);
    const Eigen::Matrix2d jac = j_.topRows<2>() * s_;
    const Eigen::Matrix2d jac_dot = dja_.topRows<2>() * s_ + j_.topRows<2>() * s_dot;
    return py::make_tuple(matrix_out(h_), vector_out(b.data(), 2), matrix_out(jac),
                          matrix_out(jac_dot));
  }

  static py::array_t<double> matrix_out(const Eigen::Matrix2d & m)
  {
    py::array_t<double> out({2, 2});
    double * p = out.mutable_data();
    p[0] = m(0, 0), p[1] = m(0, 1), p[2] = m(1, 0), p[3] = m(1, 1);
    return out;
  }

  static py::array_t<double> vector_out(const double * x, Eigen::Index n)
  {
    py::array_t<double> out(n);
    std::copy(x, x + n, out.mutable_data());
    return out;
  }

  // Tree accelerations from pinocchio::constraintDynamics at a tree state.
  Eigen::VectorXd constraint_dynamics(
    const Eigen::VectorXd & q, const Eigen::VectorXd & v, const Eigen::VectorXd & tau)
  {
    return pin::constraintDynamics(model_, cdata_, q, v, tau, cmodels_, cdatas_, prox_);
  }

  Eigen::MatrixXd tree_mass_matrix(const Eigen::VectorXd & q)
  {
    pin::crba(model_, data_, q, pin::Convention::WORLD);
    data_.M.triangularView<Eigen::StrictlyLower>() =
      data_.M.transpose().triangularView<Eigen::StrictlyLower>();
    return data_.M;
  }

  Eigen::VectorXd tree_rnea(
    const Eigen::VectorXd & q, const Eigen::VectorXd & v, const Eigen::VectorXd & a)
  {
    return pin::rnea(model_, data_, q, v, a);
  }

  // ----------------------------------------------------------------- simulation
  // RK4 steps start .. start + n_steps - 1 with the tree torque `tau` held: row i of
  // `states` (N, 2 nv) is the state at step i, row i of `tips` (N, 6) the two closure
  // frames' positions there. Returns (OK, start + n_steps) or (status, number of valid
  // samples): a failed projection invalidates sample i, a bad speed sample i + 1.
  std::pair<int, int> advance(
    Eigen::Ref<RowMatrix> states,
    Eigen::Ref<RowMatrix> tips,
    int start,
    int n_steps,
    const Eigen::VectorXd & tau,
    double h,
    double max_speed2,
    double projection_threshold)
  {
    check_rows(states, tips, start + n_steps);
    tau_ = tau;
    Eigen::VectorXd y = states.row(start).transpose();
    for (int i = start; i < start + n_steps; ++i)
    {
      const int status = checked_step(y, states, tips, i, h, max_speed2, projection_threshold);
      if (status != OK)
        return {status, status == PROJECTION ? i : i + 1};
    }
    return {OK, start + n_steps};
  }

  // The same with the affine law tau_i = offsets[i] - gain y_i sampled every `every`
  // steps and clipped to +-lim (tree torques; inf for no limit).
  std::pair<int, int> run_affine(
    Eigen::Ref<RowMatrix> states,
    Eigen::Ref<RowMatrix> tips,
    int start,
    int stop,
    const Eigen::Ref<const RowMatrix> & offsets,
    const Eigen::Ref<const RowMatrix> & gain,
    const Eigen::VectorXd & lim,
    int every,
    double h,
    double max_speed2,
    double projection_threshold)
  {
    const int nv = static_cast<int>(model_.nv);
    check_rows(states, tips, stop);
    if (offsets.rows() < stop || offsets.cols() != nv || gain.rows() != nv
        || gain.cols() != 2 * nv || lim.size() != nv || every < 1)
      throw std::invalid_argument("run_affine: arrays of the wrong shape");
    Eigen::VectorXd y = states.row(start).transpose();
    for (int i = start; i < stop; ++i)
    {
      if ((i - start) % every == 0)
      {
        tau_.noalias() = offsets.row(i).transpose() - gain * y;
        tau_ = tau_.cwiseMax(-lim).cwiseMin(lim);
      }
      const int status = checked_step(y, states, tips, i, h, max_speed2, projection_threshold);
      if (status != OK)
        return {status, status == PROJECTION ? i : i + 1};
    }
    return {OK, stop};
  }

private:
  // ----------------------------------------------------------------- closure
  // Closed-form assembly of the two legs (pinfivebar.robot.Robot._assembly_guess).
  void assembly_guess(const Eigen::Vector2d & q)
  {
    const Leg & l = legs_[0];
    const Leg & r = legs_[1];
    const double tl = l.motor_sign * q[0] + l.proximal_offset;
    const double tr = r.motor_sign * q[1] + r.proximal_offset;
    const double elx = l.mx + l.proximal * std::cos(tl), ely = l.my + l.proximal * std::sin(tl);
    const double erx = r.mx + r.proximal * std::cos(tr), ery = r.my + r.proximal * std::sin(tr);
    const double dx = erx - elx, dy = ery - ely;
    const double dist = std::hypot(dx, dy);
    const double r1 = l.distal, r2 = r.distal;
    const double tiny = 1e-12 * length_scale_;
    if (dist < tiny)
      throw std::runtime_error("the elbows coincide");
    const double a = (r1 * r1 - r2 * r2 + dist * dist) / (2.0 * dist);
    double h2 = r1 * r1 - a * a;
    const double gap = dist > r1 + r2 ? dist - (r1 + r2) : std::abs(r1 - r2) - dist;
    if (h2 < 0.0 && gap <= tiny)
      h2 = 0.0;
    if (h2 < 0.0)
      throw std::runtime_error("the loop cannot close");
    const double ux = dx / dist, uy = dy / dist, hs = sigma_ * std::sqrt(h2);
    const double px = elx + a * ux - hs * uy, py = ely + a * uy + hs * ux;
    qfull_.setZero(model_.nq);
    qfull_[motor_idx_[0]] = q[0];
    qfull_[motor_idx_[1]] = q[1];
    const double ex[2] = {elx, erx}, ey[2] = {ely, ery};
    for (int k = 0; k < 2; ++k)
    {
      const Leg & leg = legs_[k];
      const double theta = std::atan2(py - ey[k], px - ex[k]);
      qfull_[passive_idx_[k]] =
        wrap(leg.passive_sign * (theta - leg.motor_sign * q[k] - leg.distal_offset));
    }
  }

  // Closure residual (tip_a - tip_b) and the planar closure Jacobian jc_ at qfull_.
  Eigen::Vector3d closure_terms(const Eigen::VectorXd & qf)
  {
    pin::computeJointJacobians(model_, data_, qf);
    return closure_from_data();
  }

  // Closure residual (tip_a - tip_b) and the planar closure Jacobian jc_ after a pass that
  // left data_.oMi and data_.J at the configuration (computeJointJacobians or crba WORLD).
  Eigen::Vector3d closure_from_data()
  {
    j_.setZero();
    jb_.setZero();
    pin::getFrameJacobian(model_, data_, joint_a_, place_a_, LWA, j_);
    pin::getFrameJacobian(model_, data_, joint_b_, place_b_, LWA, jb_);
    jc_ = j_.topRows<2>() - jb_.topRows<2>();
    const Eigen::Vector3d pa = data_.oMi[joint_a_].act(place_a_.translation());
    const Eigen::Vector3d pb = data_.oMi[joint_b_].act(place_b_.translation());
    return pa - pb;
  }

  // Closed tree configuration for motor angles q (cached for the last q). Each Newton
  // iteration is one crba pass (WORLD convention), which also leaves the joint placements
  // and Jacobians in data_: at the solution the mass matrix is known too.
  void close(double q0, double q1)
  {
    if (!closed_)
      throw std::runtime_error("the robot has no loop closure");
    if (have_q_ && q0 == qkey_[0] && q1 == qkey_[1])
      return;
    forget();
    const Eigen::Vector2d q(q0, q1);
    assembly_guess(q);
    const int p0 = passive_idx_[0], p1 = passive_idx_[1];
    for (int it = 0; it < 20; ++it)
    {
      pin::crba(model_, data_, qfull_, pin::Convention::WORLD);
      const Eigen::Vector3d res = closure_from_data();
      if (res.norm() <= closure_tolerance_)
      {
        qkey_ = q;
        have_q_ = have_jc_ = true;
        store_mass_matrix();
        return;
      }
      const double j00 = jc_(0, p0), j01 = jc_(0, p1), j10 = jc_(1, p0), j11 = jc_(1, p1);
      const double det = j00 * j11 - j01 * j10;
      if (std::abs(det) < det_tolerance_)
        throw std::runtime_error("parallel singularity");
      qfull_[p0] -= (j11 * res[0] - j01 * res[1]) / det;
      qfull_[p1] -= (j00 * res[1] - j10 * res[0]) / det;
    }
    throw std::runtime_error("Newton iterations on the closure did not converge");
  }

  void store_mass_matrix()
  {
    m_ = data_.M;
    m_.triangularView<Eigen::StrictlyLower>() = m_.transpose().triangularView<Eigen::StrictlyLower>();
    have_m_ = true;
  }

  // Passive rows of S and J_p^-1 at the cached configuration.
  void null_space()
  {
    if (have_s_)
      return;
    if (!have_jc_)
      closure_terms(qfull_);
    const int m0 = motor_idx_[0], m1 = motor_idx_[1], p0 = passive_idx_[0], p1 = passive_idx_[1];
    const double j00 = jc_(0, p0), j01 = jc_(0, p1), j10 = jc_(1, p0), j11 = jc_(1, p1);
    const double det = j00 * j11 - j01 * j10;
    if (std::abs(det) < det_tolerance_)
      throw std::runtime_error("parallel singularity");
    jp_inv_ << j11 / det, -j01 / det, -j10 / det, j00 / det;
    Eigen::Matrix2d ja;
    ja << jc_(0, m0), jc_(0, m1), jc_(1, m0), jc_(1, m1);
    sp_ = -jp_inv_ * ja;
    s_.setZero(model_.nv, 2);
    s_(m0, 0) = 1.0;
    s_(m1, 1) = 1.0;
    s_.row(p0) = sp_.row(0);
    s_.row(p1) = sp_.row(1);
    have_s_ = true;
  }

  void mass()
  {
    if (have_h_)
      return;
    null_space();
    if (!have_m_)
    {
      pin::crba(model_, data_, qfull_, pin::Convention::WORLD);
      store_mass_matrix();
    }
    h_.noalias() = s_.transpose() * m_ * s_;
    have_h_ = true;
  }

  // S^T rnea(q, S v, S_dot v) at the cached configuration (S known). One rnea pass with
  // zero accelerations gives both the frames' classical accelerations (J_c_dot v, hence
  // a_0 = S_dot v) and rnea(q, S v, 0); rnea is affine in a: + M a_0.
  Eigen::Vector2d bias(const Eigen::Vector2d & v)
  {
    if (!have_m_)
    {
      pin::crba(model_, data_, qfull_, pin::Convention::WORLD);
      store_mass_matrix();
    }
    vtree_.noalias() = s_ * v;
    t_ = pin::rnea(model_, data_, qfull_, vtree_, zero_);
    // rnea keeps the joint accelerations with gravity (a_gf, the base accelerating at
    // -g): a uniform field adds the same classical acceleration to both frames, so the
    // difference below is the same as with the accelerations without gravity.
    for (pin::JointIndex i = 1; i < static_cast<pin::JointIndex>(model_.njoints); ++i)
      data_.a[i] = data_.a_gf[i];
    const Eigen::Vector3d d =
      pin::getFrameClassicalAcceleration(model_, data_, joint_a_, place_a_, LWA).linear()
      - pin::getFrameClassicalAcceleration(model_, data_, joint_b_, place_b_, LWA).linear();
    const Eigen::Vector2d ap = -jp_inv_ * d.head<2>();
    const int p0 = passive_idx_[0], p1 = passive_idx_[1];
    t_.noalias() += m_.col(p0) * ap[0];
    t_.noalias() += m_.col(p1) * ap[1];
    return s_.transpose() * t_;
  }

  // ----------------------------------------------------------------- integration
  void check_rows(const Eigen::Ref<RowMatrix> & states, const Eigen::Ref<RowMatrix> & tips, int last)
  {
    if (states.cols() != 2 * model_.nv || states.rows() < last + 1)
      throw std::invalid_argument("states has the wrong shape");
    if (closed_ && (tips.cols() != 6 || tips.rows() < last + 1))
      throw std::invalid_argument("tips has the wrong shape");
  }

  // step() from sample i, then store sample i + 1 and check its speed.
  int checked_step(
    Eigen::VectorXd & y,
    Eigen::Ref<RowMatrix> states,
    Eigen::Ref<RowMatrix> tips,
    int i,
    double h,
    double max_speed2,
    double projection_threshold)
  {
    if (step(y, states, tips, i, h, projection_threshold) != OK)
      return PROJECTION;
    states.row(i + 1) = y.transpose();
    const double vv = y.tail(model_.nv).squaredNorm();
    if (!(vv < max_speed2))
      return std::isfinite(vv) ? SPEED : NON_FINITE;
    return OK;
  }

  const Eigen::VectorXd & fd(const Eigen::VectorXd & qv_stage)
  {
    const int nv = static_cast<int>(model_.nv);
    return pin::constraintDynamics(
      model_, cdata_, qv_stage.head(nv), qv_stage.segment(nv, nv), tau_, cmodels_, cdatas_, prox_);
  }

  // One RK4 step of y = (q, v) in place. Records the closure frames at step i's state
  // (after a projection if the loop drifted past projection_threshold).
  int step(
    Eigen::VectorXd & y,
    Eigen::Ref<RowMatrix> states,
    Eigen::Ref<RowMatrix> tips,
    int i,
    double h,
    double projection_threshold)
  {
    const int nv = static_cast<int>(model_.nv);
    Eigen::VectorXd & s0 = stage_[0];
    s0.head(2 * nv) = y;
    s0.tail(nv) = fd(s0);
    if (closed_)
    {
      const pin::RigidConstraintData & cd = cdatas_[0];
      if ((cd.oMc1.translation() - cd.oMc2.translation()).norm() > projection_threshold)
      {
        if (!project(y))
          return PROJECTION;
        states.row(i) = y.transpose();
        s0.head(2 * nv) = y;
        s0.tail(nv) = fd(s0);
      }
      tips.row(i).head<3>() = cd.oMc1.translation().transpose();
      tips.row(i).tail<3>() = cd.oMc2.translation().transpose();
    }
    // Stage j input: y + c_j h k_{j-1}, with k = (v, a) = stage.tail(2 nv).
    const double c[3] = {0.5 * h, 0.5 * h, h};
    for (int j = 1; j < 4; ++j)
    {
      Eigen::VectorXd & s = stage_[j];
      s.head(2 * nv) = y + c[j - 1] * stage_[j - 1].tail(2 * nv);
      s.tail(nv) = fd(s);
    }
    y += (h / 6.0)
         * (stage_[0].tail(2 * nv) + 2.0 * stage_[1].tail(2 * nv) + 2.0 * stage_[2].tail(2 * nv)
            + stage_[3].tail(2 * nv));
    return OK;
  }

  // Newton steps on the passive angles from the current ones, then the passive speeds
  // (pinfivebar.simulation._projected_state).
  bool project(Eigen::VectorXd & y)
  {
    const int nv = static_cast<int>(model_.nv);
    const int m0 = motor_idx_[0], m1 = motor_idx_[1], p0 = passive_idx_[0], p1 = passive_idx_[1];
    Eigen::VectorXd q = y.head(nv);
    double j00 = 0, j01 = 0, j10 = 0, j11 = 0, det = 0;
    bool converged = false;
    for (int it = 0; it < 10; ++it)
    {
      const Eigen::Vector3d res = closure_terms(q);
      j00 = jc_(0, p0), j01 = jc_(0, p1), j10 = jc_(1, p0), j11 = jc_(1, p1);
      det = j00 * j11 - j01 * j10;
      if (!std::isfinite(res.norm()) || std::abs(det) < std::numeric_limits<double>::min())
        return false;
      if (res.norm() <= 1e-14)
      {
        converged = true;
        break;
      }
      q[p0] -= (j11 * res[0] - j01 * res[1]) / det;
      q[p1] -= (j00 * res[1] - j10 * res[0]) / det;
    }
    if (!converged)
      return false;
    const double w0 = jc_(0, m0) * y[nv + m0] + jc_(0, m1) * y[nv + m1];
    const double w1 = jc_(1, m0) * y[nv + m0] + jc_(1, m1) * y[nv + m1];
    y.head(nv) = q;
    y[nv + p0] = -(j11 * w0 - j01 * w1) / det;
    y[nv + p1] = -(j00 * w1 - j10 * w0) / det;
    forget();
    return true;
  }

  pin::Model model_;
  pin::Data data_;
  pin::Data cdata_;
  ConstraintModels cmodels_;
  ConstraintDatas cdatas_;
  pin::ProximalSettings prox_{1e-14, 1e-14, 1e-12, 20};
  std::vector<int> motor_idx_, passive_idx_;
  bool closed_ = false;
  pin::JointIndex joint_a_ = 0, joint_b_ = 0;
  pin::FrameIndex frame_a_ = 0, frame_b_ = 0;
  Eigen::Matrix<double, 6, Eigen::Dynamic> dja_, djb_;
  pin::SE3 place_a_ = pin::SE3::Identity(), place_b_ = pin::SE3::Identity();
  Leg legs_[2]{};
  double sigma_ = 1.0, length_scale_ = 1.0, det_tolerance_ = 0.0, closure_tolerance_ = 1e-13;
  // Cache of the last motor angles.
  bool have_q_ = false, have_jc_ = false, have_m_ = false, have_s_ = false, have_h_ = false;
  Eigen::Vector2d qkey_ = Eigen::Vector2d::Zero();
  Eigen::VectorXd qfull_, zero_, vtree_, tau_, t_;
  Eigen::MatrixXd m_;
  Eigen::Matrix<double, 6, Eigen::Dynamic> j_, jb_;
  Eigen::Matrix<double, 2, Eigen::Dynamic> jc_;
  Eigen::MatrixXd s_;
  Eigen::Matrix2d sp_ = Eigen::Matrix2d::Zero(), jp_inv_ = Eigen::Matrix2d::Zero(),
                  h_ = Eigen::Matrix2d::Zero();
  Eigen::VectorXd stage_[4];
};

PYBIND11_MODULE(_engine, m)
{
  m.doc() = "Compiled hot paths of pinfivebar on Pinocchio's C++ algorithms (internal).";
  m.attr("OK") = static_cast<int>(OK);
  m.attr("SPEED") = static_cast<int>(SPEED);
  m.attr("NON_FINITE") = static_cast<int>(NON_FINITE);
  m.attr("PROJECTION") = static_cast<int>(PROJECTION);
  py::class_<Engine>(m, "Engine")
    .def(
      py::init<
        const std::vector<int> &, const std::vector<int> &, const RowMatrix &,
        const std::vector<Eigen::Matrix4d> &, const std::vector<double> &, const RowMatrix &,
        const std::vector<Eigen::Matrix3d> &, const Eigen::VectorXd &, const Eigen::Vector3d &,
        const std::vector<int> &>())
    .def("set_closure", &Engine::set_closure)
    .def("full_configuration", &Engine::full_configuration)
    .def("remember", &Engine::remember)
    .def("mass_matrix", &Engine::mass_matrix)
    .def("bias_forces", &Engine::bias_forces)
    .def("forward_dynamics", &Engine::forward_dynamics)
    .def("inverse_dynamics", &Engine::inverse_dynamics)
    .def("motor_dynamics", &Engine::motor_dynamics)
    .def("constraint_dynamics", &Engine::constraint_dynamics)
    .def("tree_mass_matrix", &Engine::tree_mass_matrix)
    .def("tree_rnea", &Engine::tree_rnea)
    .def("advance", &Engine::advance)
    .def("run_affine", &Engine::run_affine);
}
