// The null-space posture task (taskspace/nullspace.py, Posture) for the compiled loop.
//
//   tau_0 = Kp (q_ref (-) q) - Kd qdot                         (Posture.reference_torque)
//   kinematic: tau_N = (I - V_r V_r^T) tau_0, V_r the right singular vectors of J with
//              sigma > rcond sigma_max (kinematic_projector, rcond 1e-6)
//   dynamic:   tau_N = tau_0 - J^T Lam (M^-1 J^T)^T tau_0    (Posture.torque)
// with Lam, M^-1 J^T those of the OSC mapping's step when the mapping is "osc", else of
// osc.task_dynamics at q (CRBA, LU solve, the damped inverse with osc.THRESHOLD).
#pragma once
#include <cmath>
#include <string>

#include <nanobind/eigen/dense.h>
#include <nanobind/nanobind.h>

#include <Eigen/Core>
#include <Eigen/LU>
#include <Eigen/SVD>

#include "osc.hpp"
#include "pin_ops.hpp"

namespace posture {
namespace nb = nanobind;
using Vec = Eigen::VectorXd;
using Mat = Eigen::MatrixXd;

struct Posture {
  bool on = false, dynamic = false;
  Vec q_ref, kp, kd;
  osc::Osc dyn;  // the task dynamics of the dynamic projector (without the OSC mapping)
  bool has_dyn = false;

  void load(const nb::dict& c, int m, int nv) {
    on = c.contains("posture") && !c["posture"].is_none();
    if (!on) return;
    nb::dict p = nb::cast<nb::dict>(c["posture"]);
    dynamic = nb::cast<bool>(p["dynamic"]);
    q_ref = nb::cast<Vec>(p["q_ref"]);
    kp = nb::cast<Vec>(p["kp"]);
    kd = nb::cast<Vec>(p["kd"]);
    dyn.threshold = nb::cast<double>(p["threshold"]);
    dyn.M = Mat::Zero(nv, nv);
    dyn.MinvJt = Mat::Zero(nv, m);
    dyn.Lam = Mat::Zero(m, m);
  }

  // osc.task_dynamics(arm, q, J): M, M^-1 J^T, the damped Lam.
  bool task_dynamics(const pinocchio::Model& model, pinocchio::Data& data, const Vec& q,
                     const Mat& J, std::string& why) {
    dyn.M = ops::crba(model, data, q);
    Eigen::PartialPivLU<Mat> lu(dyn.M);
    dyn.MinvJt = lu.solve(J.transpose());
    dyn.damped_inverse(J * dyn.MinvJt);
    has_dyn = true;
    if (!dyn.Lam.allFinite()) {
      why = "the posture's task inertia is not finite";
      return false;
    }
    return true;
  }

  // tau += tau_N; `mapped` holds Lam and M^-1 J^T when the mapping is the OSC.
  bool add(const pinocchio::Model& model, pinocchio::Data& data, const Vec& q, const Vec& v,
           const Mat& J, const osc::Osc& mapped, Vec& tau, std::string& why) {
    const Vec tau0 =
        kp.cwiseProduct(ops::difference(model, q, q_ref)) - kd.cwiseProduct(v);
    if (!dynamic) {
      Eigen::JacobiSVD<Mat> svd(J, Eigen::ComputeFullV);
      const Vec& s = svd.singularValues();
      int rank = 0;
      if (s.size() && s[0] > 0) {
        const double cut = 1e-6 * s[0];
        for (Eigen::Index r = 0; r < s.size(); ++r) {
          if (std::abs(s[r] - cut) <= 1e-9 * s[0]) {
            why = "a singular value of J is at the posture projector's cut-off";
            return false;
          }
          rank += s[r] > cut;
        }
      }
      const auto Vr = svd.matrixV().leftCols(rank);
      Mat N = -(Vr * Vr.transpose());
      N.diagonal().array() += 1.0;
      tau += N * tau0;
      return true;
    }
    const osc::Osc* d = &mapped;
    if (!mapped.on) {
      if (!task_dynamics(model, data, q, J, why)) return false;
      d = &dyn;
    }
    tau += tau0 - J.transpose() * (d->Lam * (d->MinvJt.transpose() * tau0));
    return true;
  }

  // The controller's _dyn after the run (when the OSC mapping does not export its own).
  void export_to(nb::dict& out) const {
    if (!has_dyn || out.contains("osc_M")) return;
    out["osc_M"] = dyn.M;
    out["osc_MinvJt"] = dyn.MinvJt;
    out["osc_Lam"] = dyn.Lam;
  }
};
}  // namespace posture
