// The compiled closed loop of taskspace: TaskSpaceController (PID -> J^-1 / J+ / DLS / J^T
// + g(q) - D qdot, URDF limits (brake.hpp), nominal-motor voltages) on a Plant stepped with
// the default semi-implicit scheme (taskspace/stepper.py), one control period after another,
// measured through the sensor models (sensors.hpp).
//
// It reproduces what the Python loop (taskspace/simulate.py) computes, operation by
// operation, for the cases taskspace/compiled.py accepts. Whenever the Python loop would take
// a path this file does not implement (a stop reached, a singular Jacobian, a diverging
// state, ...), the run stops and reports "handover" with the time and the reason:
// the caller then runs the Python loop from the start. Nothing here is approximated.
#include <cmath>
#include <cstdint>
#include <limits>
#include <string>
#include <vector>

#include <nanobind/eigen/dense.h>
#include <nanobind/nanobind.h>
#include <nanobind/stl/string.h>

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <Eigen/LU>
#include <Eigen/SVD>

#include "dls.hpp"
#include "osc.hpp"
#include "pin_ops.hpp"
#include "plant_extras.hpp"
#include "sensors.hpp"
#include "brake.hpp"
#include "progress.hpp"
#include "pose.hpp"
#include "posture.hpp"
#include "measures.hpp"
#include "model_cache.hpp"

namespace nb = nanobind;
using Vec = Eigen::VectorXd;
using IVec = Eigen::VectorXi;
using Mat = Eigen::MatrixXd;
using RowMat = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
using Model = pinocchio::Model;
using Data = pinocchio::Data;

namespace {

constexpr double kAbsurd = 1e16;  // |state|^2 beyond this counts as diverged (simulate.py)

enum MappingKind { kTranspose = 0, kInverse = 1, kPinv = 2, kDls = 3 };
enum AntiWindup { kConditional = 0, kBackCalculation = 1, kNone = 2 };

template <typename T>
T get(const nb::dict& cfg, const char* key) {
  return nb::cast<T>(cfg[key]);
}

struct Handover {
  std::string reason;
  double time;
};

// ---------------------------------------------------------------------------- controller
struct Controller {
  Model model;
  Data data;
  pinocchio::FrameIndex ee = 0;
  IVec rows;  // task rows of the 6-D frame Jacobian
  pose::TaskRows task;  // the task error of those rows (pose.hpp)
  int m = 0, nv = 0;
  // PID (gains broadcast to m)
  Vec kp, ki, kd, ilimit;
  bool has_ilimit = false;
  int anti_windup = kConditional;
  double tracking_time = 0.1;
  Vec e, edot, integral;
  // mapping
  int mapping = kTranspose;
  double max_condition = 1e6, rcond = 1e-6, damping = 0.01;
  dls::Damping dls_rule;  // the DLS damping (fixed or adaptive)
  osc::Osc osc;           // the operational-space mapping (mapping "osc")
  posture::Posture posture;  // the null-space posture task (posture.hpp)
  // law
  bool gravity = true, damped = false;
  Vec joint_damping;
  // limits (LimitShaper)
  bool shaper = false, shaper_on = false, eff_on = false, redundant = false;
  Vec eff, vel, lo_all, hi_all, lo_in, hi_in;
  IVec q_all, pos_q;
  brake::Limits limits;  // the acting stages
  // nominal motors (output = voltage)
  bool voltage = false, current_limited = false;
  Vec R, tg, kb, rf, vmax, imax;
  // state handed from one step to the next
  bool saturated = false, has_deficit = false, has_dtau = false;
  double ratio = 1.0, effort_ratio = 1.0;
  Vec deficit, d_tau, tau;
  Mat J;
  Eigen::Matrix<double, 6, Eigen::Dynamic> J6;
  // The loop's measurement pass over the true arm, when the model arm has its kinematics
  // (same_kinematics in Python): a step given exactly the true q takes its frame Jacobian
  // and placement (the same numbers as a second pass) instead of a pass of its own.
  const Eigen::Matrix<double, 6, Eigen::Dynamic>* shared_J6 = nullptr;
  const Vec* shared_q = nullptr;
  const pinocchio::SE3* shared_place = nullptr;
  // work vectors of a period (sized once: no allocation per period)
  Vec f, Jv, x_fk, bias, damp, wanted, current;
  Eigen::Matrix<int8_t, Eigen::Dynamic, 1> codes;

  void load(const nb::dict& c) {
    model_cache::load(model, get<std::string>(c, "model"));  // model_cache.hpp
    data = Data(model);
    ee = get<int>(c, "ee");
    rows = get<IVec>(c, "rows");
    m = static_cast<int>(rows.size());
    task.load(rows);
    nv = model.nv;
    kp = get<Vec>(c, "kp");
    ki = get<Vec>(c, "ki");
    kd = get<Vec>(c, "kd");
    has_ilimit = get<bool>(c, "has_integral_limit");
    ilimit = get<Vec>(c, "integral_limit");
    anti_windup = get<int>(c, "anti_windup");
    tracking_time = get<double>(c, "tracking_time");
    mapping = get<int>(c, "mapping");
    max_condition = get<double>(c, "max_condition");
    rcond = get<double>(c, "rcond");
    damping = get<double>(c, "damping");
    dls_rule.rule = get<int>(c, "dls_rule");
    dls_rule.lam_max = dls_rule.last = damping;
    dls_rule.threshold = get<double>(c, "dls_threshold");
    gravity = get<bool>(c, "gravity");
    joint_damping = get<Vec>(c, "joint_damping");
    damped = get<bool>(c, "damped");
    shaper = get<bool>(c, "shaper");
    if (shaper) {
      shaper_on = get<bool>(c, "shaper_on");
      eff_on = get<bool>(c, "eff_on");
      redundant = get<bool>(c, "redundant");
      eff = get<Vec>(c, "effort");
      vel = get<Vec>(c, "velocity");
      lo_all = get<Vec>(c, "lo_all");
      hi_all = get<Vec>(c, "hi_all");
      lo_in = get<Vec>(c, "lo_in");
      hi_in = get<Vec>(c, "hi_in");
      q_all = get<IVec>(c, "q_all");
      pos_q = get<IVec>(c, "pos_q");
      limits.load(c);
    }
    voltage = get<bool>(c, "voltage");
    if (voltage) {
      R = get<Vec>(c, "resistance");
      tg = get<Vec>(c, "torque_gain");
      kb = get<Vec>(c, "back_emf_gain");
      rf = get<Vec>(c, "reflected_friction");
      vmax = get<Vec>(c, "max_voltage");
      imax = get<Vec>(c, "max_current");
      current_limited = get<bool>(c, "current_limited");
    }
    e = edot = integral = Vec::Zero(m);
    deficit = Vec::Zero(m);
    d_tau = tau = Vec::Zero(nv);
    J6 = Eigen::Matrix<double, 6, Eigen::Dynamic>::Zero(6, nv);
    J = Mat::Zero(m, nv);
    codes = Eigen::Matrix<int8_t, Eigen::Dynamic, 1>::Zero(nv);
    f = Jv = x_fk = Vec::Zero(m);
    bias = damp = wanted = current = Vec::Zero(nv);
    osc.load(c, m, nv);
    posture.load(c, m, nv);
  }

  // PID.update: backward-rectangle integral with anti-windup, v = kp e + kd edot + ki I
  // (into out).
  void pid(double dt, Vec& out) {
    if (saturated && anti_windup == kConditional) {
      for (int r = 0; r < m; ++r) {
        double step = e[r] * dt;
        if (step * integral[r] > 0.0) step = 0.0;
        integral[r] += step;
      }
    } else {
      integral += dt * e;
    }
    if (anti_windup == kBackCalculation) {
      if (has_deficit) {
        for (int r = 0; r < m; ++r) {
          double t = ki[r] > 0 ? deficit[r] / (ki[r] * tracking_time) : 0.0;
          integral[r] += dt * t;
        }
      } else if (ratio < 1.0) {
        integral *= std::max(0.0, 1.0 - (1.0 - std::max(ratio, 0.0)) * dt / tracking_time);
      }
    }
    if (has_ilimit) integral = integral.cwiseMax(-ilimit).cwiseMin(ilimit);
    out = (kp.array() * e.array() + kd.array() * edot.array() + ki.array() * integral.array())
              .matrix();
  }

  // The mapping u = T(J) f (mappings.py); a case the Python mapping would treat otherwise
  // (singular J for J^-1, a failed Cholesky for DLS, a cut-off at the edge) hands over.
  bool map(const Vec& f, Vec& out, std::string& why) {
    switch (mapping) {
      case kTranspose:
        out.noalias() = J.transpose() * f;
        return true;
      case kInverse: {
        Eigen::PartialPivLU<Mat> lu(J);
        // Python rejects J only if its 2-norm condition exceeds max_condition;
        // kappa_2 <= |J|_F |J^-1|_F, so a smaller bound is safe without an SVD.
        double bound = J.norm() * lu.inverse().norm();
        if (!(std::isfinite(bound)) || bound > max_condition * (1.0 - 1e-9)) {
          Eigen::JacobiSVD<Mat> svd(J);
          const Vec& s = svd.singularValues();
          double cond = s[s.size() - 1] > 0 ? s[0] / s[s.size() - 1]
                                            : std::numeric_limits<double>::infinity();
          if (!(cond < max_condition * (1.0 - 1e-9))) {
            why = "the Jacobian is near the inverse mapping's max_condition";
            return false;
          }
        }
        out = lu.solve(f);
        return true;
      }
      case kPinv: {
        Eigen::JacobiSVD<Mat> svd(J, Eigen::ComputeThinU | Eigen::ComputeThinV);
        const Vec& s = svd.singularValues();
        double cut = rcond * s[0];
        Vec y = svd.matrixU().transpose() * f;
        for (int r = 0; r < s.size(); ++r) {
          if (std::abs(s[r] - cut) <= 1e-9 * s[0]) {
            why = "a singular value of J is at the pseudo-inverse's cut-off";
            return false;
          }
          y[r] = s[r] > cut ? y[r] / s[r] : 0.0;
        }
        out.noalias() = svd.matrixV() * y;
        return true;
      }
      case kDls: {
        if (m <= nv) {
          Mat JJt = J * J.transpose();
          JJt.diagonal().array() += dls_rule.squared(JJt);
          Eigen::LLT<Mat> llt(JJt);
          if (!factored(llt, JJt, why)) return false;
          Vec y = llt.solve(f);
          out.noalias() = J.transpose() * y;
        } else {
          Mat JtJ = J.transpose() * J;
          JtJ.diagonal().array() += dls_rule.squared(JtJ);
          Eigen::LLT<Mat> llt(JtJ);
          if (!factored(llt, JtJ, why)) return false;
          out = llt.solve(J.transpose() * f);
        }
        return true;
      }
    }
    why = "unknown mapping";
    return false;
  }

  // The Cholesky factor of the damped Gram matrix G, unless G is (near) singular there:
  // Python then takes least squares (a zero adaptive damping at a singular J), so a pivot
  // within 1e-11 of G's largest diagonal entry hands over.
  static bool factored(const Eigen::LLT<Mat>& llt, const Mat& G, std::string& why) {
    if (llt.info() == Eigen::Success) {
      const double pivot = llt.matrixLLT().diagonal().cwiseAbs2().minCoeff();
      if (pivot > 1e-11 * G.diagonal().cwiseAbs().maxCoeff()) return true;
    }
    why = "the damped least-squares Gram matrix is (near) singular";
    return false;
  }

  // Delta tau -> task space: J dtau after J^-1/J+/DLS, J M^-1 dtau after the OSC,
  // (J^T)+ dtau (lstsq, rcond 1e-6) after J^T.
  Vec map_back(const Vec& dt) const {
    if (osc.on) return osc.map_back(dt);
    if (mapping != kTranspose) return J * dt;
    Mat Jt = J.transpose();
    Eigen::JacobiSVD<Mat> svd(Jt, Eigen::ComputeThinU | Eigen::ComputeThinV);
    const Vec& s = svd.singularValues();
    Vec y = svd.matrixU().transpose() * dt;
    for (int r = 0; r < s.size(); ++r) y[r] = s[r] > 1e-6 * s[0] ? y[r] / s[r] : 0.0;
    return svd.matrixV() * y;
  }

  // LimitShaper.shape (stages 1-2); the acting stages are in brake.hpp.
  bool shape(const Vec& q, const Vec& v, Vec& tq, double dt, std::string& why) {
    codes.setZero();
    if (!shaper_on) return true;
    const int npos = static_cast<int>(pos_q.size());
    if (redundant && npos) {
      for (int r = 0; r < npos; ++r) {
        double th = q[pos_q[r]];
        if (th < lo_in[r] || th > hi_in[r]) {
          limits.spring(model, data, q, v, J, dt, tq, codes);
          break;
        }
      }
    }
    double inv_tp = 1.0 / (20.0 * dt);  // POSITION_TIME_PERIODS
    double t_v = 2.0 * dt;              // VELOCITY_PERIODS
    const Vec& a = ops::aba(model, data, q, v, tq);
    for (int i = 0; i < nv; ++i) {
      double th = q[q_all[i]];
      double v_max = std::min(vel[i], (hi_all[i] - th) * inv_tp);
      double v_min = std::max(-vel[i], (lo_all[i] - th) * inv_tp);
      double reach = v[i] + t_v * a[i];
      if (reach > v_max || reach < v_min)
        return limits.brake(model, data, q, v, a, dt, tq, codes, why);
    }
    return true;
  }

  // LimitShaper.clip (stage 3): effort saturation keeping the direction of tau - bias.
  void clip(Vec& tq, const Vec& bias) {
    effort_ratio = 1.0;
    if (!eff_on) return;
    bool any = false;
    double room_min = std::numeric_limits<double>::infinity();
    for (int i = 0; i < nv; ++i) {
      if (std::abs(tq[i]) > eff[i]) {
        any = true;
        double d = tq[i] - bias[i];
        double room = d > 0   ? (eff[i] - bias[i]) / d
                      : d < 0 ? (-eff[i] - bias[i]) / d
                              : std::numeric_limits<double>::infinity();
        room_min = std::min(room_min, room);  // numpy min: NaN would propagate (not here)
        codes[i] |= 1;                        // EFFORT
      }
    }
    if (!any) return;
    double s = std::min(std::max(room_min, 0.0), 1.0);
    for (int i = 0; i < nv; ++i) {
      double nw = bias[i] + s * (tq[i] - bias[i]);
      tq[i] = std::min(std::max(nw, -eff[i]), eff[i]);
    }
    effort_ratio = s;
  }

  // TaskSpaceController.step on the true task position x; false: hand over.
  bool step(const Vec& q, const Vec& v, const Vec& x, const Vec& xr, const Vec& xdr, double dt,
            Vec& u, std::string& why) {
    const bool shared = shared_J6 != nullptr && &q == shared_q;
    if (!shared) ops::frame_jacobian(model, data, q, ee, pinocchio::LOCAL_WORLD_ALIGNED, J6);
    const auto& F = shared ? *shared_J6 : J6;
    for (int r = 0; r < m; ++r) J.row(r) = F.row(rows[r]);
    // a camera dropout: FK
    task.difference(xr, task.measured_or_model(x, shared ? *shared_place : data.oMf[ee], x_fk),
                    e);
    Jv.noalias() = J * v;
    edot = xdr - Jv;
    pid(dt, f);
    if (osc.on) {
      if (!osc.torque(model, data, ee, rows, q, v, J, f, tau, why)) return false;
    } else if (!map(f, tau, why)) {
      return false;
    }
    if (posture.on && !posture.add(model, data, q, v, J, osc, tau, why)) return false;
    bias.setZero();
    if (gravity) {
      const Vec& g = osc.has_g ? osc.g : ops::gravity(model, data, q);
      tau += g;
      bias = g;
    }
    if (damped) {
      damp = joint_damping.cwiseProduct(v);
      if (osc.on) osc.project(damp, J);
      tau -= damp;
      bias -= damp;
    }
    has_dtau = false;
    effort_ratio = 1.0;
    if (shaper) {
      if (!shape(q, v, tau, dt, why)) return false;
      wanted = tau;
      clip(tau, bias);
      if (effort_ratio < 1.0) {
        d_tau = tau - wanted;
        has_dtau = true;
      }
    }
    if (!voltage) {
      u = tau;
      if (shaper) {  // _effort_saturation
        ratio = effort_ratio;
        saturated = ratio < 1.0;
        has_deficit = false;
        if (saturated && anti_windup == kBackCalculation && has_dtau) {
          deficit = map_back(d_tau);
          has_deficit = true;
        }
      }
      return true;
    }
    // _voltage: i* = (tau + N^2 Bm qdot)/(N Km), u = R i* + Kb N qdot, clipped.
    current = ((tau + rf.cwiseProduct(v)).array() / tg.array()).matrix();
    double r_lim = 1.0;
    if (current_limited) {
      bool over = false;
      for (int i = 0; i < nv; ++i)
        if (std::abs(current[i]) > imax[i]) {
          r_lim = over ? std::min(r_lim, imax[i] / std::abs(current[i]))
                       : imax[i] / std::abs(current[i]);
          over = true;
        }
      if (!over) r_lim = 1.0;
      current = current.cwiseMax(-imax).cwiseMin(imax);
    }
    u = R.cwiseProduct(current) + kb.cwiseProduct(v);
    {
      bool over = false;
      double rv = 0.0;
      for (int i = 0; i < nv; ++i) {
        double mag = std::abs(u[i]);
        if (mag > vmax[i]) {
          rv = over ? std::min(rv, vmax[i] / mag) : vmax[i] / mag;
          over = true;
        }
      }
      if (over) {
        r_lim = std::min(r_lim, rv);
        u = u.cwiseMax(-vmax).cwiseMin(vmax);
      }
    }
    double effort = shaper ? effort_ratio : 1.0;
    ratio = std::min(r_lim, effort);
    saturated = ratio < 1.0;
    has_deficit = false;
    if (saturated && anti_windup == kBackCalculation) {
      bool have = false;
      Vec d = Vec::Zero(m);
      if (r_lim < 1.0) {  // torque_for_voltage(u, v) - tau
        Vec cur = ((u - kb.cwiseProduct(v)).array() / R.array()).matrix();
        Vec delivered = tg.cwiseProduct(cur) - rf.cwiseProduct(v);
        d = map_back(delivered - tau);
        have = true;
      }
      if (effort < 1.0 && has_dtau) {
        Vec extra = map_back(d_tau);
        d = have ? Vec(d + extra) : extra;
        have = true;
      }
      if (have) {
        deficit = d;
        has_deficit = true;
      }
    }
    return true;
  }
};

// ---------------------------------------------------------------------------- plant
// Stepper._advance_fast of the default scheme, one substep at a time:
//   a = ABA(q_m, v_m, tau); q' = q + h v + h^2/2 a; v' = v + h a;
//   q_m' = q' + (h/2) v'; v_m' = v' + (h/2) a; i' exact for v_m held; tau' from (i', v_m', v').
struct Plant {
  Model model;
  Data data;
  pinocchio::FrameIndex ee = 0;
  int nq = 0, nv = 0;
  bool motors = false, damped = false, stops = false;
  double h = 0.0;
  int substeps = 1;
  Vec D;  // joint damping of the plant (its half-step already in the model's armature)
  Vec E, gi_u, gi_v, tau_i, tau_v, tau_u, torque_gain, refl_friction, vmax;
  IVec stop_q, stop_v;
  Vec lower, upper;
  Vec q, v, i, qm, vm, tq, a;
  bool primed = false;
  extras::PlantExtras extra;  // current limit, RK4 (plant_extras.hpp)

  void load(const nb::dict& c) {
    model_cache::load(model, get<std::string>(c, "model"));  // model_cache.hpp
    data = Data(model);
    ee = get<int>(c, "ee");
    nq = model.nq;
    nv = model.nv;
    h = get<double>(c, "h");
    substeps = get<int>(c, "substeps");
    D = get<Vec>(c, "damping");
    damped = get<bool>(c, "damped");
    motors = get<bool>(c, "motors");
    if (motors) {
      E = get<Vec>(c, "E");
      gi_v = get<Vec>(c, "gi_v");
      gi_u = get<Vec>(c, "gi_u");
      tau_i = get<Vec>(c, "tau_i");
      tau_v = get<Vec>(c, "tau_v");
      tau_u = get<Vec>(c, "tau_u");
      torque_gain = get<Vec>(c, "torque_gain");
      refl_friction = get<Vec>(c, "reflected_friction");
      vmax = get<Vec>(c, "max_voltage");
    }
    extra.load(c, motors);
    stops = get<bool>(c, "stops");
    stop_q = get<IVec>(c, "stop_q");
    stop_v = get<IVec>(c, "stop_v");
    lower = get<Vec>(c, "lower");
    upper = get<Vec>(c, "upper");
    q = get<Vec>(c, "q0");
    v = get<Vec>(c, "v0");
    i = motors ? get<Vec>(c, "i0") : Vec::Zero(0);
    qm = q + (0.5 * h) * v;  // set_state
    vm = v;
    tq = Vec::Zero(nv);
    a = Vec::Zero(nv);
  }

  void torque(const Vec& u) {  // tau = w @ TT
    if (motors) {
      tq = tau_i.cwiseProduct(i) + tau_v.cwiseProduct(vm) + tau_u.cwiseProduct(u);
      if (damped) tq -= D.cwiseProduct(v);
    } else if (damped) {
      tq = u - D.cwiseProduct(v);
    } else {
      tq = u;
    }
  }

  void prime(const Vec& u) {  // Stepper._prime
    Vec now = motors ? Vec(torque_gain.cwiseProduct(i) - refl_friction.cwiseProduct(v)) : u;
    now = now - D.cwiseProduct(v);
    const Vec& a0 = ops::aba(model, data, q, v, now);
    vm = v + (0.5 * h) * a0;
    primed = true;
  }

  bool advance(const Vec& u, std::string& why) {
    if (!primed) prime(u);
    if (extra.rk4 || extra.friction || stops) {  // plant_extras.hpp
      extras::advance(*this, u);
      return true;
    }
    torque(u);
    const double hh = 0.5 * h * h, half = 0.5 * h;
    for (int n = 0; n < substeps; ++n) {
      a = ops::aba(model, data, qm, vm, tq);
      if (motors) i = E.cwiseProduct(i) + gi_v.cwiseProduct(vm) + gi_u.cwiseProduct(u);
      q += h * v + hh * a;
      v += h * a;
      qm = q + half * v;
      vm = v + half * a;
      extra.clip_current(i);
      torque(u);
    }
    return true;
  }
};

nb::dict run(const nb::dict& plant_cfg, const nb::dict& ctrl_cfg, const nb::dict& run_cfg) {
  Plant plant;
  Controller ctrl;
  plant.load(plant_cfg);
  ctrl.load(ctrl_cfg);
  const int n_steps = get<int>(run_cfg, "n_steps");
  const double dt = get<double>(run_cfg, "dt");
  const RowMat X = get<RowMat>(run_cfg, "x_des");
  const RowMat XD = get<RowMat>(run_cfg, "xd_des");
  const RowMat XDD = get<RowMat>(run_cfg, "xdd_des");
  pose::TaskRows plant_rows;  // the plant arm's task rows: x = [p; log3(R)][rows]
  plant_rows.load(get<IVec>(run_cfg, "rows"));
  measures::Log measured;  // det J, manipulability, condition per sample (measures.hpp)
  const int nq = plant.nq, nv = plant.nv, ni = plant.motors ? nv : 0, m = ctrl.m;
  const int n = n_steps + 1;
  RowMat state = RowMat::Zero(n, nq + nv + ni);
  RowMat xs = RowMat::Zero(n, m);
  RowMat us = RowMat::Constant(n, nv, std::numeric_limits<double>::quiet_NaN());
  Eigen::Matrix<int8_t, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> codes =
      Eigen::Matrix<int8_t, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>::Zero(n, nv);
  Eigen::Matrix<double, 6, Eigen::Dynamic> J6 = Eigen::Matrix<double, 6, Eigen::Dynamic>::Zero(6, nv);
  Vec x(m), u(nv), xr(m), xdr(m);
  sense::Sensors sens;
  sens.load(run_cfg, dt, m);
  progress::Bar bar;
  bar.load(run_cfg);
  RowMat xms = RowMat::Zero(sens.on ? n : 0, m);
  measured.load(n, get<IVec>(run_cfg, "rows"), nv);
  if (run_cfg.contains("shared_kinematics") && get<bool>(run_cfg, "shared_kinematics")) {
    ctrl.shared_J6 = &J6;  // the pass below, over plant.q (an encoder reading is not it)
    ctrl.shared_q = &plant.q;
    ctrl.shared_place = &plant.data.oMf[plant.ee];
  }
  // The logged error x_des (-) x of a task with orientation rows is the controller's error
  // of the period when the controller sees the true x on the same rows (no sensors): the
  // same kernel on the same numbers, kept per period instead of recomputed after the run.
  const IVec run_rows = get<IVec>(run_cfg, "rows");
  bool keep_errors = plant_rows.has_angular() && !sens.on && run_rows.size() == ctrl.rows.size() &&
                     run_rows == ctrl.rows;
  RowMat errors = RowMat::Zero(keep_errors ? n : 0, m);
  std::string why;
  double t_stop = -1.0;
  int k = 0;
  for (; k <= n_steps; ++k) {
    const double t = k * dt;
    state.row(k).head(nq) = plant.q.transpose();
    state.row(k).segment(nq, nv) = plant.v.transpose();
    if (ni) state.row(k).tail(ni) = plant.i.transpose();
    ops::frame_jacobian(plant.model, plant.data, plant.q, plant.ee, pinocchio::LOCAL_WORLD_ALIGNED,
                        J6);
    plant_rows.coordinates(ops::update_frame_placement(plant.model, plant.data, plant.ee), x);
    measured.record(k, J6);
    xs.row(k) = x.transpose();
    xr = X.row(k).transpose();
    xdr = XD.row(k).transpose();
    if (!sens.measure(k, plant.q, plant.v, xs, xms, why)) {
      t_stop = t;
      break;
    }
    if (ctrl.osc.on) ctrl.osc.xdd = XDD.row(k).transpose();
    if (!ctrl.step(sens.q(plant.q), sens.v(plant.v), sens.x(x), xr, xdr, dt, u, why)) {
      t_stop = t;
      break;
    }
    codes.row(k) = ctrl.codes.transpose();
    if (keep_errors) {
      double sum = 0.0;  // a non-finite x: the controller took its model's FK (recompute)
      for (int r = 0; r < m; ++r) sum += x[r];
      if (std::isfinite(sum)) errors.row(k) = ctrl.e.transpose();
      else keep_errors = false;
    }
    if (plant.motors) u = u.cwiseMax(-plant.vmax).cwiseMin(plant.vmax);
    us.row(k) = u.transpose();
    if (!std::isfinite(u.squaredNorm())) {
      why = "the controller returned a non-finite or overflowing command";
      t_stop = t;
      break;
    }
    if (k == n_steps) break;
    if (!plant.advance(u, why)) {
      t_stop = t;
      break;
    }
    double s2 = plant.q.squaredNorm() + plant.v.squaredNorm() + plant.i.squaredNorm();
    if (!(s2 < kAbsurd)) {
      why = "the state diverged";
      t_stop = t;
      break;
    }
    bar.advanced(k);
  }
  nb::dict out;
  out["handover"] = t_stop >= 0.0;
  out["reason"] = why;
  out["time"] = t_stop;
  out["state"] = state;
  out["x"] = xs;
  sens.report(out, xms);
  out["det_j"] = measured.det_j();
  out["manipulability"] = measured.manipulability();
  out["condition"] = measured.condition();
  // the logged error x_des (-) x (a position-only task: x_des - x, computed in Python)
  if (plant_rows.has_angular() && t_stop < 0.0)
    out["task_error"] = keep_errors ? errors : plant_rows.differences(X, xs, n);
  out["u"] = us;
  out["codes"] = codes;
  out["error"] = ctrl.e;
  out["error_rate"] = ctrl.edot;
  out["integral"] = ctrl.integral;
  out["saturated"] = ctrl.saturated;
  out["ratio"] = ctrl.ratio;
  out["effort_ratio"] = ctrl.effort_ratio;
  out["deficit"] = ctrl.has_deficit ? nb::cast(ctrl.deficit) : nb::none();
  out["d_tau"] = ctrl.has_dtau ? nb::cast(ctrl.d_tau) : nb::none();
  out["tau"] = ctrl.tau;
  out["J"] = ctrl.J;
  out["last_damping"] = ctrl.dls_rule.last;
  ctrl.osc.export_to(out);
  ctrl.posture.export_to(out);
  return out;
}

// The model as this module reads it back (to check the hand-over of a pin.Model).
std::string roundtrip(const std::string& text) {
  Model model;
  ops::load_model(model, text);
  return ops::save_model(model);
}

// The model cache's counters (model_cache.hpp), emptied afterwards if clear.
nb::dict cache_stats(bool clear) {
  const model_cache::Stats s = model_cache::cache().stats();
  if (clear) model_cache::cache().clear();
  nb::dict out;
  out["hits"] = s.hits;
  out["misses"] = s.misses;
  out["size"] = s.size;
  out["capacity"] = model_cache::kCapacity;
  return out;
}

}  // namespace

NB_MODULE(_loop, mod) {
  mod.doc() = "taskspace's compiled closed loop (see taskspace.compiled)";
  mod.def("run", &run, nb::arg("plant"), nb::arg("controller"), nb::arg("run"));
  mod.def("roundtrip", &roundtrip, nb::arg("text"));
  mod.def("model_cache", &cache_stats, nb::arg("clear") = false);
  // 2: the plant config carries "rk4", "limited" and the motor arrays;
  // 3: the controller config carries "dls_rule", "dls_threshold" and "osc*"
  // 4: the plant config carries the friction, stop and RK4 settings
  // 5: the run returns det_j, manipulability and condition per sample, not the frame Jacobians
  mod.attr("ABI") = 5;
}
