// The acting stages of taskspace/limits.py's LimitShaper for the compiled loop: the
// null-space spring of a redundant arm near a position limit (stage 1,
// LimitShaper._null_space_spring) and the speed/position brake (stage 2,
// LimitShaper._brake and _clamp), operation by operation as the Python code computes them.
//
// Stage 1: for each joint i in the zone of width rho_i inside a position limit, at a
// distance d_i from it, tau_p,i = M_ii [+-omega^2 (rho_i - d_i)^+ - 2 omega qdot_i]
// (omega = 1 / (POSITION_PERIODS dt)), added as N^T tau_p = tau_p - J^T (J^T)^+ tau_p.
// Stage 2: the accelerations a = FD(q, qdot, tau) outside their windows [a_lo, a_hi] are
// held at the edge, the worst first, the free joints solving M_FF a_F = tau_F - h_F -
// M_FC a_C; the torque is then RNEA(q, qdot, clip(a)).
#pragma once
#include <cmath>
#include <cstdint>
#include <limits>
#include <string>
#include <vector>

#include <nanobind/eigen/dense.h>
#include <nanobind/nanobind.h>

#include <Eigen/Core>
#include <Eigen/LU>
#include <Eigen/SVD>

#include "pin_ops.hpp"

namespace brake {

using Vec = Eigen::VectorXd;
using IVec = Eigen::VectorXi;
using Mat = Eigen::MatrixXd;
using Codes = Eigen::Matrix<int8_t, Eigen::Dynamic, 1>;

constexpr double kPositionPeriods = 10.0;      // limits.POSITION_PERIODS
constexpr double kPositionTimePeriods = 20.0;  // limits.POSITION_TIME_PERIODS
constexpr double kVelocityPeriods = 2.0;       // limits.VELOCITY_PERIODS
constexpr int8_t kVelocity = 2, kPosition = 4;  // limits.VELOCITY, limits.POSITION

struct Limits {
  IVec pos_v, pos_q, q_all;  // DOFs with position limits, their q entries; q entry of each DOF
  Vec zone, lo, hi, lo_in, hi_in, vel, lo_all, hi_all;

  // The shaper's arrays (taskspace/compiled.py, _controller_config).
  void load(const nanobind::dict& c) {
    auto vec = [&](const char* key) { return nanobind::cast<Vec>(c[key]); };
    pos_v = nanobind::cast<IVec>(c["pos_v"]);
    pos_q = nanobind::cast<IVec>(c["pos_q"]);
    q_all = nanobind::cast<IVec>(c["q_all"]);
    zone = vec("zone");
    lo = vec("lo");
    hi = vec("hi");
    lo_in = vec("lo_in");
    hi_in = vec("hi_in");
    vel = vec("velocity");
    lo_all = vec("lo_all");
    hi_all = vec("hi_all");
  }

  // Stage 1 where a joint is in its zone: tau += N^T tau_p; sets POSITION on those joints.
  void spring(const ops::Model& model, ops::Data& data, const Vec& q, const Vec& v,
              const Mat& J, double dt, Vec& tau, Codes& codes) const {
    const int nv = static_cast<int>(v.size());
    const double omega = 1.0 / (kPositionPeriods * dt);
    Vec m_diag = ops::crba(model, data, q).diagonal();
    Vec spring = Vec::Zero(nv);
    for (int k = 0; k < pos_v.size(); ++k) {
      const double th = q[pos_q[k]];
      if (!(th < lo_in[k] || th > hi_in[k])) continue;
      const int i = pos_v[k];
      const bool low = th < lo_in[k];
      const double away = low ? 1.0 : -1.0;
      const double d = low ? th - lo[k] : hi[k] - th;
      const double depth = std::max(zone[k] - d, 0.0);  // np.clip(., 0, None)
      spring[i] = m_diag[i] * (away * omega * omega * depth - 2.0 * omega * v[i]);
      codes[i] |= kPosition;
    }
    // np.linalg.pinv(J.T): V diag(1/s) U^T, singular values <= 1e-15 s_max dropped
    Mat Jt = J.transpose();
    Eigen::JacobiSVD<Mat> svd(Jt, Eigen::ComputeThinU | Eigen::ComputeThinV);
    Vec s = svd.singularValues();
    const double cut = 1e-15 * (s.size() ? s.maxCoeff() : 0.0);
    for (int r = 0; r < s.size(); ++r) s[r] = s[r] > cut ? 1.0 / s[r] : 0.0;
    Mat pinv = svd.matrixV() * (s.asDiagonal() * svd.matrixU().transpose());
    Vec y = pinv * spring;
    tau = tau + (spring - Jt * y);
  }

  // Stage 2 for a = FD(q, qdot, tau) outside its window: tau = RNEA(q, qdot, clip(a)); false
  // (and why) for a non-finite acceleration, which the Python code treats otherwise.
  bool brake(const ops::Model& model, ops::Data& data, const Vec& q, const Vec& v, Vec a,
             double dt, Vec& tau, Codes& codes, std::string& why) const {
    const int nv = static_cast<int>(v.size());
    const double inv_tp = 1.0 / (kPositionTimePeriods * dt);
    const double t_v = kVelocityPeriods * dt;
    Vec v_max(nv), v_min(nv), a_hi(nv), a_lo(nv);
    for (int i = 0; i < nv; ++i) {
      const double th = q[q_all[i]];
      v_max[i] = std::min(vel[i], (hi_all[i] - th) * inv_tp);
      v_min[i] = std::max(-vel[i], (lo_all[i] - th) * inv_tp);
      a_hi[i] = (v_max[i] - v[i]) / t_v;
      a_lo[i] = (v_min[i] - v[i]) / t_v;
    }
    std::vector<bool> held(nv, false);
    if (!clamp(model, data, q, v, tau, a, a_lo, a_hi, held)) {
      why = "a non-finite acceleration in the limits' speed/position brake";
      return false;
    }
    for (int i = 0; i < nv; ++i) {
      a[i] = std::min(std::max(a[i], a_lo[i]), a_hi[i]);
      if (!held[i]) continue;
      const bool by_position = v_max[i] < vel[i] || v_min[i] > -vel[i];
      codes[i] |= by_position ? kPosition : kVelocity;
    }
    tau = ops::rnea(model, data, q, v, a);
    return true;
  }

 private:
  // LimitShaper._clamp (before its final clip); false if an acceleration is not finite.
  static bool clamp(const ops::Model& model, ops::Data& data, const Vec& q, const Vec& v,
                    const Vec& tau, Vec& a, const Vec& a_lo, const Vec& a_hi,
                    std::vector<bool>& held) {
    const int nv = static_cast<int>(v.size());
    const Mat M = ops::crba(model, data, q);
    const Vec h = ops::rnea(model, data, q, v, Vec::Zero(nv));
    const Vec scale = (a_hi - a_lo).cwiseMax(1e-12);
    for (int it = 0; it < nv; ++it) {
      double sum = 0.0;
      for (int i = 0; i < nv; ++i) sum += a[i];
      if (!std::isfinite(sum)) return false;
      int worst = -1;
      double top = 0.0;
      for (int i = 0; i < nv; ++i) {
        if (held[i]) continue;
        const double ex = std::max(a[i] - a_hi[i], a_lo[i] - a[i]) / scale[i];
        if (ex > top) {
          worst = i;
          top = ex;
        }
      }
      if (worst < 0) break;
      held[worst] = true;
      a[worst] = std::min(std::max(a[worst], a_lo[worst]), a_hi[worst]);
      std::vector<int> free, fixed;
      for (int i = 0; i < nv; ++i) (held[i] ? fixed : free).push_back(i);
      if (free.empty()) break;
      const int nf = static_cast<int>(free.size()), nc = static_cast<int>(fixed.size());
      Mat Mff(nf, nf), Mfc(nf, nc);
      Vec rhs(nf), ac(nc);
      for (int c = 0; c < nc; ++c) ac[c] = a[fixed[c]];
      for (int r = 0; r < nf; ++r) {
        for (int c = 0; c < nf; ++c) Mff(r, c) = M(free[r], free[c]);
        for (int c = 0; c < nc; ++c) Mfc(r, c) = M(free[r], fixed[c]);
      }
      rhs = (tau(free) - h(free)) - Mfc * ac;
      Vec af = Eigen::PartialPivLU<Mat>(Mff).solve(rhs);
      for (int r = 0; r < nf; ++r) a[free[r]] = af[r];
    }
    return true;
  }
};

}  // namespace brake
