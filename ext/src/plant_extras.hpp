// The plant's motor current limit and the classical RK4 substep, for loop.cpp's Plant.
//
// They mirror taskspace/stepper.py (Stepper._advance_limited: |i| <= max_current after each
// substep) and taskspace/stepper_general.py (substep_rk4 and derivative: damping explicit,
// the motor current integrated with the mechanics, pin.integrate being plain addition on
// the revolute/prismatic arms the compiled loop accepts). The functions are templates on
// the Plant so that loop.cpp only needs one call per hook.
#pragma once
#include <nanobind/eigen/dense.h>
#include <nanobind/nanobind.h>

#include <Eigen/Core>

#include "pin_ops.hpp"

namespace extras {
namespace nb = nanobind;
using Vec = Eigen::VectorXd;

// The plant's extra configuration (taskspace/compiled.py::_plant_config).
struct PlantExtras {
  bool limited = false;  // Stepper._limited: a finite max_current on some motor
  bool rk4 = false;      // integrator="rk4" (Stepper._substep_general with substep_rk4)
  Vec imax;              // max_current [A] (inf where unlimited)
  Vec R, L, kb;          // resistance, inductance, back-EMF gain (joint side) of the motors

  void load(const nb::dict& c, bool motors) {
    limited = nb::cast<bool>(c["limited"]);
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
  Vec tau = -(p.D.cwiseProduct(v));  // tau_c is zero: no Coulomb friction here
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

// substep_general for integrator="rk4" without friction: the RK4 substep, the stop test of
// Impulses.needed (the trapezoidal position after the substep beyond a limit: hand over),
// the current clip.
template <class P>
bool rk4_period(P& p, const Vec& u, std::string& why) {
  const double half = 0.5 * p.h;
  for (int n = 0; n < p.substeps; ++n) {
    const Vec q_old = p.q, v_old = p.v;
    substep_rk4(p, u);
    if (p.stops) {
      for (int r = 0; r < p.stop_q.size(); ++r) {
        double qs = q_old[p.stop_q[r]] + half * (v_old[p.stop_v[r]] + p.v[p.stop_v[r]]);
        if (qs > p.upper[r] || qs < p.lower[r]) {
          why = "a joint reached its position stop";
          return false;
        }
      }
    }
    p.extra.clip_current(p.i);
  }
  return true;
}

}  // namespace extras
