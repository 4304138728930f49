// Operational-space control (taskspace/osc.py) for the compiled loop's controller.
//
// With the mapping "osc" the PID output f is a task acceleration and the torque is
//   tau = J^T Lam (xdd_d + f - Jdot qdot) [+ C(q, qdot) qdot + D_urdf qdot],
//   Lam = (J M^-1 J^T)^-1, damped on its Jacobi scaling near singularities,
// computed from the controller's model with the same Pinocchio calls, in the same order,
// as osc.osc_torque / task_dynamics / bias_acceleration / damped_inverse. The joint damping
// -D qdot of the law is projected into the dynamically consistent null space
// ((I - J^T Jbar^T) D qdot) and an undelivered torque maps back as J M^-1 dtau
// (controller._add_bias, _controller_drive.map_back).
#pragma once
#include <algorithm>
#include <cmath>
#include <string>

#include <nanobind/eigen/dense.h>
#include <nanobind/nanobind.h>

#include <Eigen/Core>
#include <Eigen/Eigenvalues>
#include <Eigen/LU>

#include "pin_ops.hpp"

namespace osc {
namespace nb = nanobind;
using Vec = Eigen::VectorXd;
using IVec = Eigen::VectorXi;
using Mat = Eigen::MatrixXd;

struct Osc {
  bool on = false, coriolis = true;
  double threshold = 1e-5;  // epsilon of the damped inverse (osc.THRESHOLD)
  Vec xdd;                  // this period's reference acceleration xdd_d (m,)
  Mat M, MinvJt, Lam;       // TaskDynamics after the last step
  Vec g;                    // g(q) of the Coriolis term (reused by the gravity bias)
  bool has_g = false;
  Vec zeros;

  void load(const nb::dict& c, int m, int nv) {
    on = nb::cast<bool>(c["osc"]);
    if (!on) return;
    threshold = nb::cast<double>(c["osc_threshold"]);
    coriolis = nb::cast<bool>(c["osc_coriolis"]);
    xdd = Vec::Zero(m);
    M = Mat::Zero(nv, nv);
    MinvJt = Mat::Zero(nv, m);
    Lam = Mat::Zero(m, m);
    zeros = Vec::Zero(nv);
  }

  // osc.damped_inverse: A^-1 of A = J M^-1 J^T on S = A / (d d^T), d_i = sqrt(max(A_ii,
  // 1e-300)); eigenvalues s >= eps inverted, smaller ones as max(s, 0) / eps^2.
  void damped_inverse(const Mat& A) {
    const Eigen::Index m = A.rows();
    Vec d(m);
    for (Eigen::Index r = 0; r < m; ++r) d[r] = std::sqrt(std::max(A(r, r), 1e-300));
    const Mat dd = d * d.transpose();
    const Mat S = (A.array() / dd.array()).matrix();
    Eigen::SelfAdjointEigenSolver<Mat> eig(S);  // the lower triangle, as numpy's eigh
    const Vec& s = eig.eigenvalues();
    const double thr2 = threshold * threshold;
    Vec inv(m);
    for (Eigen::Index r = 0; r < m; ++r)
      inv[r] = s[r] >= threshold ? 1.0 / std::max(s[r], threshold) : std::max(s[r], 0.0) / thr2;
    const Mat& V = eig.eigenvectors();
    Lam = ((V * inv.asDiagonal()) * V.transpose()).array() / dd.array();
  }

  // osc.osc_torque (no gravity): tau = J^T Lam (a - Jdot qdot) [+ C qdot + D_urdf qdot],
  // a = xdd_d + f. J is the controller's task Jacobian at q (rows of the LWA frame Jacobian).
  bool torque(const pinocchio::Model& model, pinocchio::Data& data, pinocchio::FrameIndex ee,
              const IVec& rows, const Vec& q, const Vec& v, const Mat& J, const Vec& f,
              Vec& tau, std::string& why) {
    M = ops::crba(model, data, q);
    Eigen::PartialPivLU<Mat> lu(M);  // np.linalg.solve(M, J.T): LU with partial pivoting
    MinvJt = lu.solve(J.transpose());
    const Mat A = J * MinvJt;
    damped_inverse(A);
    if (!Lam.allFinite()) {
      why = "the operational-space task inertia is not finite";
      return false;
    }
    ops::forward_kinematics(model, data, q, v, zeros);
    const Eigen::Matrix<double, 6, 1> acc =
        ops::frame_classical_acceleration(model, data, ee, pinocchio::LOCAL_WORLD_ALIGNED)
            .toVector();
    Vec a = xdd + f;
    for (Eigen::Index r = 0; r < rows.size(); ++r) a[r] -= acc[rows[r]];
    tau.noalias() = J.transpose() * (Lam * a);
    has_g = false;
    if (coriolis) {  // C qdot and the model's URDF viscous damping
      g = ops::gravity(model, data, q);
      has_g = true;
      tau += ops::rnea(model, data, q, v, zeros) - g;
      tau += model.damping.cwiseProduct(v);
    }
    return true;
  }

  // controller._add_bias with the OSC: D qdot minus its task part J^T Lam J M^-1 D qdot.
  void project(Vec& damping, const Mat& J) const {
    damping -= J.transpose() * (Lam * (MinvJt.transpose() * damping));
  }

  // _controller_drive.map_back with the OSC: J M^-1 dtau.
  Vec map_back(const Vec& d_tau) const { return MinvJt.transpose() * d_tau; }

  void export_to(nb::dict& out) const {
    if (!on) return;
    out["osc_M"] = M;
    out["osc_MinvJt"] = MinvJt;
    out["osc_Lam"] = Lam;
  }
};
}  // namespace osc
