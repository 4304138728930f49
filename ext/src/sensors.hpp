// The sensor models of taskspace/sensors.py (Sensors.measure_joints, Sensors.measure_task)
// for the compiled loop.
//
// Encoders: q_m = res * round(q / res) (round half to even, as numpy.round), and the speed
// is the backward difference (q_m - q_m,prev) / dt (zero at the first sample).
//
// Camera: the frame schedule (rate, latency) and the random draws (dropout, noise) do not
// depend on the state, so taskspace/compiled.py runs Sensors.measure_task beforehand on a
// zero task position, in the loop's order, with the run's Generator: sample k's reading is
// then  x[src_k] + offset_k  where src_k is the sample whose frame the camera holds at k
// (-1: none has arrived yet; the reading is NaN) and offset_k that frame's noise (NaN for a
// lost frame). Python computes a frame as x + noise, the same IEEE addition.
#pragma once
#include <cmath>
#include <cstdint>
#include <limits>
#include <string>

#include <nanobind/eigen/dense.h>
#include <nanobind/nanobind.h>

#include <Eigen/Core>

namespace sense {

using Vec = Eigen::VectorXd;
using IVec = Eigen::VectorXi;
using RowMat = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

struct Sensors {
  bool on = false, encoders = false, camera = false, noisy = false;
  double res = 0.0, dt = 0.0;
  IVec src;       // per sample: the sample whose frame is held (-1: none yet)
  RowMat offset;  // per sample: the held frame's noise (NaN: a lost frame or none yet)
  Vec q_prev, qm, vm, xm;
  bool has_prev = false;

  // The run's "sensors" entry (absent or None: exact measurements); m task rows.
  void load(const nanobind::dict& run_cfg, double period, int m) {
    if (!run_cfg.contains("sensors") || run_cfg["sensors"].is_none()) return;
    nanobind::dict c = nanobind::cast<nanobind::dict>(run_cfg["sensors"]);
    on = true;
    dt = period;
    xm = Vec::Zero(m);
    encoders = nanobind::cast<bool>(c["encoders"]);
    if (encoders) res = nanobind::cast<double>(c["resolution"]);
    camera = nanobind::cast<bool>(c["camera"]);
    if (camera) {
      noisy = nanobind::cast<bool>(c["noisy"]);
      src = nanobind::cast<IVec>(c["src"]);
      offset = nanobind::cast<RowMat>(c["offset"]);
    }
  }

  // The readings of sample k (xs: the true task positions of samples 0..k), the camera's
  // logged in xms; false (and why) when the encoders read NaN/Inf: the Python loop stops.
  bool measure(int k, const Vec& q, const Vec& v, const RowMat& xs, RowMat& xms,
               std::string& why) {
    if (!on) return true;
    if (!joints(q, v)) {
      why = "the encoders gave a non-finite reading";
      return false;
    }
    task(k, xs);
    xms.row(k) = xm.transpose();
    return true;
  }

  const Vec& q(const Vec& q_true) const { return on && encoders ? qm : q_true; }
  const Vec& v(const Vec& v_true) const { return on && encoders ? vm : v_true; }
  const Vec& x(const Vec& x_true) const { return on ? xm : x_true; }

  // What the caller needs to leave taskspace.Sensors as the Python loop leaves it.
  void report(nanobind::dict& out, const RowMat& xms) const {
    if (!on) return;
    out["x_measured"] = xms;
    out["encoder_q"] = has_prev ? nanobind::cast(q_prev) : nanobind::none();
  }

 private:
  // Sensors.measure_joints; false when the reading is not finite.
  bool joints(const Vec& q, const Vec& v) {
    if (!encoders) return true;
    qm.resize(q.size());
    for (int r = 0; r < q.size(); ++r) qm[r] = std::nearbyint(q[r] / res) * res;
    if (has_prev) {
      vm = (qm - q_prev) / dt;
    } else {
      vm = Vec::Zero(v.size());
    }
    q_prev = qm;
    has_prev = true;
    return std::isfinite(qm.dot(qm) + vm.dot(vm));
  }

  // Sensors.measure_task at sample k.
  void task(int k, const RowMat& xs) {
    if (!camera) {
      xm = xs.row(k).transpose();
      return;
    }
    const int j = src[k];
    for (int r = 0; r < xm.size(); ++r) {
      double off = offset(k, r);
      if (j < 0 || std::isnan(off)) {
        xm[r] = std::numeric_limits<double>::quiet_NaN();
      } else {
        xm[r] = noisy ? xs(j, r) + off : xs(j, r);
      }
    }
  }
};

}  // namespace sense
