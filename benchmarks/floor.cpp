// The C++ floor of the closed-loop benchmark: lean.py's loop, written in C++.
//
// Built by floor.py with g++ against the pin wheel's headers and libpinocchio_default
// (no -ffast-math). The models are rebuilt from the numbers of the Python models (joint
// types, parents and placements, link inertias, armature, gravity, the end-effector frame):
// the same model, without the Boost serialization headers that made the build take more
// than ten minutes on the 2-core benchmark machine. One call of
// floor_run is one closed-loop run: the law
//   tau = J^T (kp e + ki I + kd edot) + g(q) - D qdot,   I += e dt,
// on motors u = a tau + b qdot clipped at +-vmax with the conditional anti-windup, and the
// plant's scheme per substep (midpoint state, exact armature current, ABA with the
// trapezoidal URDF damping folded into the plant model's armature), logging q, v, i, x,
// u and e per sample and det J, sqrt(det J J^T), cond(J) after the loop. With spec.osc the
// law is the operational-space one (lean_osc.py):
//   tau = J^T Lam (xdd_d + f - Jdot qdot) + C qdot + D_urdf qdot + g - (I - J^T Lam J M^-1) D qdot,
// Lam = (J M^-1 J^T)^-1 damped on its Jacobi scaling, f the PID output above.

#include <cmath>
#include <cstring>
#include <string>
#include <vector>

#include <Eigen/Dense>

#include "pinocchio/algorithm/aba.hpp"
#include "pinocchio/algorithm/crba.hpp"
#include "pinocchio/algorithm/kinematics.hpp"
#include "pinocchio/algorithm/frames.hpp"
#include "pinocchio/algorithm/rnea.hpp"
#include "pinocchio/multibody.hpp"
#include "pinocchio/spatial.hpp"

using Eigen::Map;
using Eigen::MatrixXd;
using Eigen::VectorXd;
using RowMajor = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

struct Models {
  pinocchio::Model control, plant;
  pinocchio::Data control_data, plant_data;
};

// Per-joint arrays of the motors (absent for an ideal torque drive).
struct Motors {
  const double *E, *i_u, *i_v, *tau_i, *tau_v, *tau_u, *a, *b, *vmax, *kt, *bm;
};

struct Spec {
  int n, substeps, ee, m, pose, motors, nstops;
  double dt;
  const long *rows;  // task rows of the 6-row frame Jacobian (m)
  const double *kp, *ki, *kd, *damping, *plant_damping, *q0, *xd, *xd_dot;
  Motors mot;
  const long *stop_q;
  const double *lower, *upper;
  int osc;                // 1: the operational-space law (torque drives, position rows)
  double eps;             // the damped inverse's threshold
  const double *xd_ddot;  // (n + 1) x m desired accelerations (osc)
};

struct Log {  // row-major (n + 1) x width arrays
  double *q, *v, *i, *x, *u, *e, *det, *manip, *cond;
};

// A serial or branched chain of one-axis joints, as numbers (row-major 3x3 rotations).
struct ModelSpec {
  int njoints;
  const int *types;           // 0..2: revolute about x, y, z; 3..5: prismatic along x, y, z
  const int *parents;         // parent joint of each joint (0: the universe)
  const double *placements;   // njoints x 12: R (9), p (3) of the joint in its parent
  const double *inertias;     // njoints x 13: mass, lever (3), rotational inertia (9)
  const double *armature;     // nv
  const double *gravity;      // 3
  int frame_joint;            // the end-effector frame: parent joint and placement (12)
  const double *frame_placement;
  const double *damping;      // nv: the URDF viscous joint damping (the OSC's D_urdf)
};

static pinocchio::SE3 placement(const double *a) {
  Eigen::Matrix3d R;
  R << a[0], a[1], a[2], a[3], a[4], a[5], a[6], a[7], a[8];
  return pinocchio::SE3(R, Eigen::Vector3d(a[9], a[10], a[11]));
}

static pinocchio::JointModel joint(int type) {
  switch (type) {
    case 0: return pinocchio::JointModelRX();
    case 1: return pinocchio::JointModelRY();
    case 2: return pinocchio::JointModelRZ();
    case 3: return pinocchio::JointModelPX();
    case 4: return pinocchio::JointModelPY();
    default: return pinocchio::JointModelPZ();
  }
}

static pinocchio::Model build(const ModelSpec &s) {
  pinocchio::Model model;
  for (int j = 0; j < s.njoints; ++j) {
    auto id = model.addJoint(s.parents[j], joint(s.types[j]), placement(s.placements + 12 * j),
                             "joint" + std::to_string(j + 1));
    const double *in = s.inertias + 13 * j;
    Eigen::Matrix3d I;
    I << in[4], in[5], in[6], in[7], in[8], in[9], in[10], in[11], in[12];
    model.inertias[id] =
        pinocchio::Inertia(in[0], Eigen::Vector3d(in[1], in[2], in[3]), pinocchio::Symmetric3(I));
  }
  model.armature = Map<const VectorXd>(s.armature, model.nv);
  model.damping = Map<const VectorXd>(s.damping, model.nv);
  model.gravity.linear(Eigen::Vector3d(s.gravity[0], s.gravity[1], s.gravity[2]));
  model.addFrame(pinocchio::Frame("ee", s.frame_joint, placement(s.frame_placement),
                                  pinocchio::OP_FRAME));
  return model;
}

extern "C" {

// The controller's and the plant's models; the end-effector frame is the last frame.
void *floor_load(const ModelSpec *control, const ModelSpec *plant) {
  auto *m = new Models();
  m->control = build(*control);
  m->plant = build(*plant);
  m->control_data = pinocchio::Data(m->control);
  m->plant_data = pinocchio::Data(m->plant);
  return m;
}

int floor_frame(void *handle) {
  return static_cast<int>(static_cast<Models *>(handle)->control.nframes - 1);
}

void floor_free(void *handle) { delete static_cast<Models *>(handle); }

// A^-1 of the SPD A = J M^-1 J^T, damped on D^-1/2 A D^-1/2 (D = diag A): scaled
// eigenvalues below eps are divided by eps^2 instead of inverted (taskspace.osc).
static MatrixXd damped_inverse(const MatrixXd &A, double eps) {
  VectorXd d = A.diagonal().cwiseMax(1e-300).cwiseSqrt();
  MatrixXd dd = d * d.transpose();
  Eigen::SelfAdjointEigenSolver<MatrixXd> eig(A.cwiseQuotient(dd));
  const VectorXd &s = eig.eigenvalues();
  VectorXd inv(s.size());
  for (long r = 0; r < s.size(); ++r)
    inv(r) = s(r) >= eps ? 1.0 / std::max(s(r), eps) : std::max(s(r), 0.0) / (eps * eps);
  const MatrixXd &W = eig.eigenvectors();
  return (W * inv.asDiagonal() * W.transpose()).cwiseQuotient(dd);
}

// The operational-space torque at (q, v) for the PID output f (spec.osc; comment at the top).
static VectorXd osc_torque(Models &M, const Spec &s, const MatrixXd &J, const VectorXd &q,
                           const VectorXd &v, const VectorXd &f, const VectorXd &xdd) {
  const long nv = J.cols(), m = J.rows();
  pinocchio::crba(M.control, M.control_data, q);
  MatrixXd Mq = M.control_data.M;
  Mq.triangularView<Eigen::StrictlyLower>() = Mq.transpose();
  MatrixXd MinvJt = Mq.partialPivLu().solve(J.transpose());
  MatrixXd Lam = damped_inverse(J * MinvJt, s.eps);
  const VectorXd zero = VectorXd::Zero(nv);
  pinocchio::forwardKinematics(M.control, M.control_data, q, v, zero);
  const auto acc = pinocchio::getFrameClassicalAcceleration(
      M.control, M.control_data, s.ee, pinocchio::LOCAL_WORLD_ALIGNED);
  VectorXd jdot_v(m);
  for (long r = 0; r < m; ++r) jdot_v(r) = acc.toVector()(s.rows[r]);
  VectorXd tau = J.transpose() * (Lam * (f + xdd - jdot_v));
  const VectorXd g = pinocchio::computeGeneralizedGravity(M.control, M.control_data, q);
  const VectorXd c = pinocchio::rnea(M.control, M.control_data, q, v, zero);
  tau += c - g + M.control.damping.cwiseProduct(v) + g;
  Map<const VectorXd> D(s.damping, nv);
  if (D.any()) {
    VectorXd dv = D.cwiseProduct(v);
    dv -= J.transpose() * (Lam * (MinvJt.transpose() * dv));
    tau -= dv;
  }
  return tau;
}

static void measures(const std::vector<MatrixXd> &Js, const Spec &s, const Log &log) {
  for (int k = 0; k <= s.n; ++k) {
    const MatrixXd &J = Js[k];
    const long m = J.rows(), nv = J.cols();
    MatrixXd JJt = J * J.transpose();
    log.det[k] = m == nv ? J.determinant() : NAN;
    log.manip[k] = std::sqrt(std::max(JJt.determinant(), 0.0));
    MatrixXd small = m > nv ? MatrixXd(J.transpose() * J) : JJt;
    Eigen::SelfAdjointEigenSolver<MatrixXd> eig(small, Eigen::EigenvaluesOnly);
    const VectorXd &lam = eig.eigenvalues();
    double c = std::sqrt(lam(lam.size() - 1) / std::max(lam(0), 0.0));
    log.cond[k] = std::isfinite(c) ? c : INFINITY;
  }
}

// Returns 0, or 1 + the control step at which the state diverged or crossed a stop.
int floor_run(void *handle, const Spec *sp, const Log *lp) {
  Models &M = *static_cast<Models *>(handle);
  const Spec &s = *sp;
  const Log &log = *lp;
  const int nv = M.plant.nv, m = s.m, n = s.n;
  const double dt = s.dt, h = dt / s.substeps, hh = 0.5 * h;
  Map<const VectorXd> kp(s.kp, m), ki(s.ki, m), kd(s.kd, m), D(s.damping, nv),
      Dp(s.plant_damping, nv);
  const bool damped = Dp.any(), ctrl_damped = D.any(), motors = s.motors != 0;
  Map<const RowMajor> XD(s.xd, n + 1, m), XDD(s.xd_dot, n + 1, m);
  Map<const RowMajor> XDDD(s.osc ? s.xd_ddot : s.xd, n + 1, m);
  Map<RowMajor> Q(log.q, n + 1, nv), V(log.v, n + 1, nv), I(log.i, n + 1, nv),
      X(log.x, n + 1, m), U(log.u, n + 1, nv), ERR(log.e, n + 1, m);
  std::vector<Eigen::Matrix3d> RD;
  if (s.pose)
    for (int k = 0; k <= n; ++k)
      RD.push_back(pinocchio::exp3(Eigen::Vector3d(XD.row(k).tail<3>().transpose())));
  std::vector<MatrixXd> Js(n + 1, MatrixXd(m, nv));
  pinocchio::Data::Matrix6x J6 = pinocchio::Data::Matrix6x::Zero(6, nv);
  VectorXd q = Map<const VectorXd>(s.q0, nv), v = VectorXd::Zero(nv), i = VectorXd::Zero(nv);
  VectorXd integral = VectorXd::Zero(m), x(m), e(m), step(m), f(m), tau(nv), u(nv);
  VectorXd a_prev(nv), qm(nv), vm(nv), tau_m(nv), v_new(nv);
  bool saturated = false, primed = false;
  for (int k = 0; k <= n; ++k) {
    Q.row(k) = q;
    V.row(k) = v;
    I.row(k) = i;
    J6.setZero();
    pinocchio::computeFrameJacobian(M.control, M.control_data, q, s.ee,
                                    pinocchio::LOCAL_WORLD_ALIGNED, J6);
    MatrixXd &J = Js[k];
    for (int r = 0; r < m; ++r) J.row(r) = J6.row(s.rows[r]);
    const pinocchio::SE3 &place = M.control_data.oMf[s.ee];
    if (s.pose) {
      x.head<3>() = place.translation();
      x.tail<3>() = pinocchio::log3(place.rotation());
      e = XD.row(k).transpose() - x;
      e.tail<3>() = pinocchio::log3(RD[k] * place.rotation().transpose());
    } else {
      for (int r = 0; r < m; ++r) x(r) = place.translation()(s.rows[r]);
      e = XD.row(k).transpose() - x;
    }
    X.row(k) = x;
    ERR.row(k) = e;
    step = e * dt;
    if (saturated)
      for (int r = 0; r < m; ++r)
        if (step(r) * integral(r) > 0.0) step(r) = 0.0;
    integral += step;
    f = kp.cwiseProduct(e) + ki.cwiseProduct(integral) +
        kd.cwiseProduct(XDD.row(k).transpose() - J * v);
    if (s.osc) {
      tau = osc_torque(M, s, J, q, v, f, XDDD.row(k).transpose());
    } else {
      tau = J.transpose() * f +
            pinocchio::computeGeneralizedGravity(M.control, M.control_data, q);
      if (ctrl_damped) tau -= D.cwiseProduct(v);
    }
    if (motors) {
      saturated = false;
      for (int j = 0; j < nv; ++j) {
        double raw = s.mot.a[j] * tau(j) + s.mot.b[j] * v(j);
        u(j) = std::min(std::max(raw, -s.mot.vmax[j]), s.mot.vmax[j]);
        saturated = saturated || u(j) != raw;
      }
    } else {
      u = tau;
    }
    U.row(k) = u;
    if (k == n) break;
    if (!primed) {  // the first substep's q̈_prev: the start state under u (or the motors)
      for (int j = 0; j < nv; ++j)
        tau_m(j) = (motors ? s.mot.kt[j] * i(j) - s.mot.bm[j] * v(j) : u(j)) - Dp(j) * v(j);
      a_prev = pinocchio::aba(M.plant, M.plant_data, q, v, tau_m);
      primed = true;
    }
    for (int sub = 0; sub < s.substeps; ++sub) {
      qm = q + hh * v;
      vm = v + hh * a_prev;
      if (motors) {
        for (int j = 0; j < nv; ++j) {
          tau_m(j) = s.mot.tau_i[j] * i(j) + s.mot.tau_v[j] * vm(j) + s.mot.tau_u[j] * u(j);
          i(j) = s.mot.E[j] * i(j) + s.mot.i_u[j] * u(j) - s.mot.i_v[j] * vm(j);
        }
      } else {
        tau_m = u;
      }
      if (damped) tau_m -= Dp.cwiseProduct(v);
      a_prev = pinocchio::aba(M.plant, M.plant_data, qm, vm, tau_m);
      v_new = v + h * a_prev;
      q += hh * (v + v_new);
      v = v_new;
    }
    if (!(q.squaredNorm() + v.squaredNorm() < 1e16)) return 1 + k;
    for (int j = 0; j < s.nstops; ++j) {
      double qs = q(s.stop_q[j]);
      if (qs > s.upper[j] || qs < s.lower[j]) return 1 + k;
    }
  }
  measures(Js, s, log);
  return 0;
}

}  // extern "C"
