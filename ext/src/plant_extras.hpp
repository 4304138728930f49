// The plant's motor current limit, Coulomb friction and RK4 substeps, for loop.cpp's Plant.
//
// They mirror taskspace/stepper.py (Stepper._advance_limited: |i| <= max_current after each
// substep), taskspace/stepper_contact.py (advance_hooked: the default scheme substep by
// substep with the friction and stop impulses, impulses.hpp), taskspace/impulses.py
// (Impulses.needed / velocity) and taskspace/stepper_general.py (substep_general with
// substep_rk4 and derivative: damping explicit, the sliding friction held over the
// substep, the motor current integrated with the mechanics; pin.integrate is plain
// addition on the revolute/prismatic arms the compiled loop accepts). The functions are
// templates on the Plant so that loop.cpp only needs one call per hook.
#pragma once
#include <map>
#include <memory>
#include <string>

#include <nanobind/eigen/dense.h>
#include <nanobind/nanobind.h>

#include <Eigen/Cholesky>
#include <Eigen/Core>

#include "impulses.hpp"
#include "pin_ops.hpp"

namespace extras {
namespace nb = nanobind;
using Vec = Eigen::VectorXd;

// The physical and midpoint state of a period (Stepper._saved).
struct Saved {
  Vec q, v, i, qm, vm, tq, a;
};

// The plant's extra configuration (taskspace/compiled.py::_plant_config).
struct PlantExtras {
  bool limited = false;  // Stepper._limited: a finite max_current on some motor
  bool rk4 = false;      // integrator="rk4" (Stepper._substep_general with substep_rk4)
  bool friction = false; // Coulomb joint friction (every period substep by substep)
  Vec imax;              // max_current [A] (inf where unlimited)
  Vec R, L, kb;          // resistance, inductance, back-EMF gain (joint side) of the motors
  Vec neg_f, hf;         // -F [N m] and h F [N m s] (Impulses.hf)
  Eigen::VectorXi fj;    // the frictional joints
  Vec tau_c;             // the sliding friction -F sign(qdot_n) of a substep
  bool lockable = false; // Stepper._lockable: stops, no friction, no current limit
  bool near_stop = false;  // Stepper._near_stop: the last period ended close to a stop
  struct Locked {
    pinocchio::Model model;
    pinocchio::Data data;
  };
  std::map<std::string, std::unique_ptr<Locked>> locked;  // locked_model's cache, by mask
  Saved before;  // stop_period's state before its fast pass (reused: no allocation per period)

  void load(const nb::dict& c, bool motors) {
    limited = nb::cast<bool>(c["limited"]);
    friction = nb::cast<bool>(c["friction"]);
    neg_f = nb::cast<Vec>(c["neg_friction"]);
    hf = nb::cast<Vec>(c["hf"]);
    fj = nb::cast<Eigen::VectorXi>(c["friction_joints"]);
    tau_c = Vec::Zero(neg_f.size());
    lockable = nb::cast<bool>(c["lockable"]);
    rk4 = nb::cast<bool>(c["rk4"]);
    if (motors) {
      imax = nb::cast<Vec>(c["max_current"]);
      R = nb::cast<Vec>(c["resistance"]);
      L = nb::cast<Vec>(c["inductance"]);
      kb = nb::cast<Vec>(c["back_emf_gain"]);
    }
  }

  // np.clip(i, -max_current, max_current, out=i)
  void clip_current(Vec& i) const {
    if (limited) i = i.cwiseMax(-imax).cwiseMin(imax);
  }
};

// derivative(st, q, v, i): (q', v', i') = (v, ABA(q, v, tau), di/dt), with
// tau = (tau_c - D v) [+ u for a torque drive | + N Km i - N^2 Bm v for motors].
template <class P>
void derivative(P& p, const Vec& q, const Vec& v, const Vec& i, const Vec& u, Vec& a, Vec& di) {
  Vec tau = p.extra.tau_c - p.D.cwiseProduct(v);
  if (!p.motors) {
    a = ops::aba(p.model, p.data, q, v, Vec(u + tau));
    return;
  }
  const PlantExtras& x = p.extra;
  tau += p.torque_gain.cwiseProduct(i) - p.refl_friction.cwiseProduct(v);
  a = ops::aba(p.model, p.data, q, v, tau);
  di = ((u - x.R.cwiseProduct(i) - x.kb.cwiseProduct(v)).array() / x.L.array()).matrix();
}

// substep_rk4: one classical Runge-Kutta 4 substep of (q, v, i) in place.
template <class P>
void substep_rk4(P& p, const Vec& u) {
  const double h = p.h;
  const int nv = p.nv;
  const bool mot = p.motors;
  Vec a1(nv), a2(nv), a3(nv), a4(nv), i1, i2, i3, i4;
  const Vec &q = p.q, &v = p.v, &i = p.i;
  derivative(p, q, v, i, u, a1, i1);
  const Vec v1 = v, q2 = q + (0.5 * h) * v1, v2 = v + (0.5 * h) * a1;
  const Vec c2 = mot ? Vec(i + (0.5 * h) * i1) : Vec(0);
  derivative(p, q2, v2, c2, u, a2, i2);
  const Vec q3 = q + (0.5 * h) * v2, v3 = v + (0.5 * h) * a2;
  const Vec c3 = mot ? Vec(i + (0.5 * h) * i2) : Vec(0);
  derivative(p, q3, v3, c3, u, a3, i3);
  const Vec q4 = q + h * v3, v4 = v + h * a3;
  const Vec c4 = mot ? Vec(i + h * i3) : Vec(0);
  derivative(p, q4, v4, c4, u, a4, i4);
  const Vec dq = (v1 + 2.0 * v2 + 2.0 * v3 + v4) / 6.0;
  const Vec dv = (a1 + 2.0 * a2 + 2.0 * a3 + a4) / 6.0;
  p.q = q + h * dq;
  p.v += h * dv;
  if (mot) p.i += h * Vec((i1 + 2.0 * i2 + 2.0 * i3 + i4) / 6.0);
}

// Impulses.needed: a frictional joint stuck or reversing, or a joint about to cross a stop.
template <class P>
bool needed(const P& p, const Vec& q, const Vec& v, const Vec& vn) {
  const Eigen::VectorXi& fj = p.extra.fj;
  for (int r = 0; r < fj.size(); ++r)
    if (v[fj[r]] * vn[fj[r]] <= 0.0) return true;
  if (!p.stops) return false;
  const double half = 0.5 * p.h;
  for (int r = 0; r < p.stop_q.size(); ++r) {
    const double qs = q[p.stop_q[r]] + half * (v[p.stop_v[r]] + vn[p.stop_v[r]]);
    if (qs > p.upper[r] || qs < p.lower[r]) return true;
  }
  return false;
}

// M(q)^-1 as joint_physics._minverse computes it (computeMinverse, made symmetric).
template <class P>
Eigen::MatrixXd inverse_mass(P& p, const Vec& q) {
  return ops::minverse(p.model, p.data, q);
}

// Impulses.velocity: qdot_{n+1} after the impulses, W = M^-1 at q_at.
template <class P>
Vec velocity(P& p, const Vec& q_at, const Vec& q, const Vec& v, Vec v_next) {
  const PlantExtras& x = p.extra;
  const int nv = p.nv;
  const Eigen::MatrixXd W = inverse_mass(p, q_at);
  Vec hf = x.hf;
  if (x.friction) {
    Vec moved = Vec::Zero(nv);
    bool moving = false;
    for (int k = 0; k < nv; ++k) {
      const bool free = x.hf[k] > 0 && v[k] * v_next[k] <= 0.0;
      if (!free) hf[k] = 0.0;
      if (free && x.tau_c[k] != 0.0) {
        moved[k] = x.tau_c[k];
        moving = true;
      }
    }
    if (moving) v_next = v_next - p.h * Vec(W * moved);
  }
  Vec lo = Vec::Constant(nv, -impulses::kInf), hi = Vec::Constant(nv, impulses::kInf);
  const double k2 = 2.0 / p.h;
  for (int r = 0; r < p.stop_q.size(); ++r) {
    const int iv = p.stop_v[r];
    const double qs = q[p.stop_q[r]];
    hi[iv] = std::max((p.upper[r] - qs) * k2 - v[iv], 0.0);
    lo[iv] = std::min((p.lower[r] - qs) * k2 - v[iv], 0.0);
  }
  return impulses::project_velocities(W, v_next, hf, lo, hi);
}

// _update_near_stop: within twice the distance a joint covers in a period at its speed.
template <class P>
void update_near_stop(P& p) {
  const double period = p.h * p.substeps;
  bool near = false;
  for (int r = 0; r < p.stop_q.size(); ++r) {
    const double margin = std::abs(p.v[p.stop_v[r]]) * (2.0 * period) + 1e-6;
    const double qs = p.q[p.stop_q[r]];
    if (qs > p.upper[r] - margin || qs < p.lower[r] + margin) near = true;
  }
  p.extra.near_stop = near;
}

// advance_hooked (friction, or a period near or across a stop): the default scheme one substep at a time;
// where an impulse is needed, qdot_{n+1} from velocity() and the acceleration slot
// (qdot_{n+1} - qdot_n)/h, the next midpoint velocity from the smooth acceleration.
template <class P>
void hooked_period(P& p, const Vec& u) {
  PlantExtras& x = p.extra;
  const double h = p.h, hh = 0.5 * h * h, half = 0.5 * h;
  const int nv = p.nv;
  p.torque(u);
  for (int n = 0; n < p.substeps; ++n) {
    Vec tau_in = p.tq;
    if (x.friction) {
      for (int k = 0; k < nv; ++k)
        x.tau_c[k] = x.neg_f[k] * static_cast<double>((p.v[k] > 0) - (p.v[k] < 0));
      tau_in = tau_in + x.tau_c;
    }
    Vec a = ops::aba(p.model, p.data, p.qm, p.vm, tau_in);
    const Vec v_next = p.v + h * a;
    const bool impulse = needed(p, p.q, p.v, v_next);
    Vec a_smooth, v_new;
    if (impulse) {
      a_smooth = a;
      v_new = velocity(p, p.qm, p.q, p.v, v_next);
      a = (v_new - p.v) * (1.0 / h);
    }
    const bool was_still = impulse && p.v.isZero(0.0);
    if (p.motors) p.i = p.E.cwiseProduct(p.i) + p.gi_v.cwiseProduct(p.vm) + p.gi_u.cwiseProduct(u);
    p.q += h * p.v + hh * a;
    p.v += h * a;
    p.qm = p.q + half * p.v;
    p.vm = p.v + half * a;
    p.a = a;
    if (impulse) {
      for (int k = 0; k < nv; ++k) p.vm[k] = v_new[k] + half * (v_new[k] == 0.0 ? 0.0 : a_smooth[k]);
      if (!p.motors && was_still && v_new.isZero(0.0)) {
        p.torque(u);
        break;  // held still under a held torque: the other substeps are this one
      }
    }
    x.clip_current(p.i);
    p.torque(u);
  }
  if (p.stops) update_near_stop(p);
}

// substep_general for integrator="rk4": the sliding friction, the RK4 substep, the friction
// and stop impulses with the trapezoidal position, the current clip.
template <class P>
void rk4_period(P& p, const Vec& u) {
  PlantExtras& x = p.extra;
  const double half = 0.5 * p.h;
  for (int n = 0; n < p.substeps; ++n) {
    if (x.fj.size())
      for (int k = 0; k < p.nv; ++k)
        x.tau_c[k] = x.neg_f[k] * static_cast<double>((p.v[k] > 0) - (p.v[k] < 0));
    const Vec q_old = p.q, v_old = p.v;
    substep_rk4(p, u);
    if (needed(p, q_old, v_old, p.v)) {
      p.v = velocity(p, q_old, q_old, v_old, p.v);
      p.q = q_old + half * (v_old + p.v);
    }
    x.clip_current(p.i);
  }
}

template <class P>
Saved save(const P& p) {
  return {p.q, p.v, p.i, p.qm, p.vm, p.tq, p.a};
}
// save into s (its vectors keep their storage: no allocation once sized)
template <class P>
void save_into(const P& p, Saved& s) {
  s.q = p.q, s.v = p.v, s.i = p.i, s.qm = p.qm, s.vm = p.vm, s.tq = p.tq, s.a = p.a;
}
template <class P>
void restore(P& p, const Saved& s) {
  p.q = s.q, p.v = s.v, p.i = s.i, p.qm = s.qm, p.vm = s.vm, p.tq = s.tq, p.a = s.a;
}

// _advance_fast on a given model (the plant's, or a locked copy of it).
template <class P>
void fast_period(P& p, const Vec& u, const pinocchio::Model& model, pinocchio::Data& data) {
  const double h = p.h, hh = 0.5 * h * h, half = 0.5 * h;
  p.torque(u);
  for (int n = 0; n < p.substeps; ++n) {
    p.a = ops::aba(model, data, p.qm, p.vm, p.tq);
    if (p.motors) p.i = p.E.cwiseProduct(p.i) + p.gi_v.cwiseProduct(p.vm) + p.gi_u.cwiseProduct(u);
    p.q += h * p.v + hh * p.a;
    p.v += h * p.a;
    p.qm = p.q + half * p.v;
    p.vm = p.v + half * p.a;
    p.extra.clip_current(p.i);
    p.torque(u);
  }
}

constexpr double kOnStop = 1e-9;  // stepper_contact.ON_STOP

// resting: the stops whose joint sits on its limit at rest ("" if none).
template <class P>
std::string resting_mask(const P& p) {
  std::string mask(p.stop_q.size(), '\0');
  bool any = false;
  for (int r = 0; r < p.stop_q.size(); ++r) {
    const double qs = p.q[p.stop_q[r]];
    if (p.v[p.stop_v[r]] == 0.0 && (qs >= p.upper[r] - kOnStop || qs <= p.lower[r] + kOnStop)) {
      mask[r] = 1;
      any = true;
    }
  }
  return any ? mask : std::string();
}

// locked_model: the plant's model with a huge armature on the joints of mask (cached).
template <class P>
PlantExtras::Locked& locked_model(P& p, const std::string& mask) {
  auto& slot = p.extra.locked[mask];
  if (!slot) {
    slot = std::make_unique<PlantExtras::Locked>();
    slot->model = p.model;
    const double scale = ops::crba(p.model, p.data, p.q).diagonal().maxCoeff();
    Vec armature = slot->model.armature;
    for (int r = 0; r < p.stop_v.size(); ++r)
      if (mask[r]) armature[p.stop_v[r]] += 1e9 * std::max(scale, 1e-12);
    slot->model.armature = armature;
    slot->data = pinocchio::Data(slot->model);
  }
  return *slot;
}

// advance_locked: a period with the joints resting on their stops held there.
template <class P>
void locked_period(P& p, const Vec& u, const std::string& mask) {
  const Saved s = save(p);
  PlantExtras::Locked& lk = locked_model(p, mask);
  fast_period(p, u, lk.model, lk.data);
  const int ns = static_cast<int>(p.stop_q.size());
  std::string held(ns, '\0');
  bool redo = false;
  for (int r = 0; r < ns; ++r) {
    const double qs = p.q[p.stop_q[r]], vs = p.v[p.stop_v[r]];
    const bool on_up = mask[r] && qs >= p.upper[r] - kOnStop && vs >= 0.0;
    const bool on_low = mask[r] && qs <= p.lower[r] + kOnStop && vs <= 0.0;
    held[r] = on_up || on_low;
    const bool crossed = (qs > p.upper[r] || qs < p.lower[r]) && !mask[r];
    if (crossed || (mask[r] && !held[r])) redo = true;
  }
  if (redo) {  // a stop hit, or a held joint released
    restore(p, s);
    hooked_period(p, u);
    return;
  }
  for (int r = 0; r < ns; ++r) {
    if (!held[r]) continue;
    const int iq = p.stop_q[r], iv = p.stop_v[r];
    p.q[iq] = p.qm[iq] = s.q[iq];
    p.v[iv] = p.vm[iv] = 0.0;
  }
  p.torque(u);
  p.extra.near_stop = true;
}

// Stepper.advance for an arm with stops and neither friction nor RK4: resting on a stop
// (locked), near a stop (substep by substep), else the fast pass, redone substep by
// substep if it ended beyond a stop.
template <class P>
void stop_period(P& p, const Vec& u) {
  PlantExtras& x = p.extra;
  if (x.lockable) {
    const std::string mask = resting_mask(p);
    if (!mask.empty()) {
      locked_period(p, u, mask);
      return;
    }
  }
  if (x.near_stop) {
    hooked_period(p, u);
    return;
  }
  Saved& s = x.before;
  save_into(p, s);
  fast_period(p, u, p.model, p.data);
  bool crossed = false;
  for (int r = 0; r < p.stop_q.size(); ++r) {
    const double qs = p.q[p.stop_q[r]];
    if (qs > p.upper[r] || qs < p.lower[r]) crossed = true;
  }
  if (crossed) {
    restore(p, s);
    hooked_period(p, u);
  }
}

// Stepper.advance for what loop.cpp's fast loop does not cover.
template <class P>
void advance(P& p, const Vec& u) {
  if (p.extra.rk4) rk4_period(p, u);
  else if (p.extra.friction) hooked_period(p, u);
  else stop_period(p, u);
}

}  // namespace extras
