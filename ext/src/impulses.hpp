// The friction and stop impulses of a substep: taskspace/impulses.py, operation by operation.
//
// project_velocities finds v = v_free + W p with |p_i| <= hf_i (stick-slip Coulomb
// friction) and v_low <= v <= v_high (stops), the maximal-dissipation solution, by the
// same active-set iteration (one-joint scalar solution, modes, linear solve of the fixed
// joints, mode switches, projected Gauss-Seidel on a cycle) as the Python function.
#pragma once
#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

#include <Eigen/Core>
#include <Eigen/LU>

namespace impulses {
using Vec = Eigen::VectorXd;
using Mat = Eigen::MatrixXd;
constexpr double kInf = std::numeric_limits<double>::infinity();

// Python's max(a, b) / min(a, b) on floats (the first argument when equal).
inline double pmax(double a, double b) { return b > a ? b : a; }
inline double pmin(double a, double b) { return b < a ? b : a; }

// The one-joint solution min(max(max(v0 - t, 0) + min(v0 + t, 0), lo), hi).
inline double scalar(double v0, double t, double lo, double hi) {
  return pmin(pmax(pmax(v0 - t, 0.0) + pmin(v0 + t, 0.0), lo), hi);
}

// _initial_modes: 0 stuck, +-1 sliding, +-2 on the upper/lower bound.
inline std::vector<int> initial_modes(const Vec& vf, const Vec& f, const Vec& thr,
                                      const Vec& lo, const Vec& hi) {
  const int n = static_cast<int>(vf.size());
  std::vector<int> modes(n);
  for (int k = 0; k < n; ++k) {
    int mode = vf[k] > thr[k] ? 1 : (vf[k] < -thr[k] ? -1 : 0);
    if (f[k] == 0 && mode == 0) mode = 1;
    double one_d = mode ? vf[k] - mode * thr[k] : vf[k];
    if (one_d > hi[k]) mode = 2;
    if (one_d < lo[k]) mode = -2;
    modes[k] = mode;
  }
  return modes;
}

// _switch: the modes consistent with the impulses p and velocities v of the last solve.
inline std::vector<int> switch_modes(const std::vector<int>& mode, const Vec& p, const Vec& v,
                                     const Vec& hf, const Vec& lo, const Vec& hi) {
  std::vector<int> nw = mode;
  for (size_t k = 0; k < mode.size(); ++k) {
    const int m = mode[k];
    const double f = hf[k], pi = p[k], vi = v[k];
    const double tol = 1e-12 * (1.0 + std::abs(f));
    const bool frictional = f > 0;
    if (m == 0) {
      if (pi > (lo[k] == 0.0 ? kInf : f) + tol) nw[k] = -1;
      if (pi < (hi[k] == 0.0 ? -kInf : -f) - tol) nw[k] = 1;
    } else if (m == 1 || m == -1) {
      if (frictional && m * vi < 0) nw[k] = 0;
      if ((m == 1 || !frictional) && vi > hi[k]) nw[k] = 2;
      if ((m == -1 || !frictional) && vi < lo[k]) nw[k] = -2;
    } else if (m == 2 && pi > -f + tol) {
      nw[k] = 1;
    } else if (m == -2 && pi < f - tol) {
      nw[k] = -1;
    }
  }
  return nw;
}

// _gauss_seidel: joint by joint, the exact scalar solution, until still.
inline Vec gauss_seidel(const Mat& W, const Vec& v_free, const Vec& hf, const Vec& lo,
                        const Vec& hi, int sweeps = 2000) {
  const int n = static_cast<int>(v_free.size());
  Vec p = Vec::Zero(n), v = v_free;
  for (int s = 0; s < sweeps; ++s) {
    double change = 0.0;
    for (int k = 0; k < n; ++k) {
      const double w = W(k, k);
      const double v0 = v[k] - w * p[k];
      const double vi = scalar(v0, hf[k] * w, lo[k], hi[k]);
      const double dp = (vi - v0) / w - p[k];
      if (dp != 0.0) {
        p[k] += dp;
        v += W.col(k) * dp;
        change = pmax(change, std::abs(dp));
      }
    }
    if (change < 1e-14 * (1.0 + p.cwiseAbs().maxCoeff())) break;
  }
  return p;
}

struct ActiveSet {
  Vec p;
  std::vector<int> fixed;  // indices into the candidates
  std::vector<double> target;
};

// _active_set on the candidates (W, v_free, ... already restricted to them).
inline ActiveSet active_set(const Mat& W, const Vec& vf, const Vec& hf, const Vec& lo,
                            const Vec& hi, int max_iter) {
  const int n = static_cast<int>(vf.size());
  const Vec thr = hf.cwiseProduct(W.diagonal());
  std::vector<int> mode = initial_modes(vf, hf, thr, lo, hi);
  ActiveSet out;
  out.p = Vec::Zero(n);
  Vec& p = out.p;
  for (int it = 0; it < max_iter; ++it) {
    std::vector<int> fixed, slide;
    std::vector<double> target;
    for (int k = 0; k < n; ++k) {
      const int m = mode[k];
      if (m == 0 || m == 2 || m == -2) {
        fixed.push_back(k);
        target.push_back(m == 2 ? hi[k] : (m == -2 ? lo[k] : 0.0));
      } else {
        slide.push_back(k);
      }
    }
    for (int k : slide) p[k] = -static_cast<double>(mode[k]) * hf[k];
    if (!fixed.empty()) {
      const int nf = static_cast<int>(fixed.size());
      Mat Wff(nf, nf);
      Vec rhs(nf);
      for (int r = 0; r < nf; ++r) {
        double ws = 0.0;  // W[fixed, slide] @ p[slide]
        for (int k : slide) ws += W(fixed[r], k) * p[k];
        rhs[r] = target[r] - vf[fixed[r]] - ws;
        for (int c = 0; c < nf; ++c) Wff(r, c) = W(fixed[r], fixed[c]);
      }
      const Vec pf = Eigen::PartialPivLU<Mat>(Wff).solve(rhs);
      for (int r = 0; r < nf; ++r) p[fixed[r]] = pf[r];
    }
    const Vec v = vf + W * p;
    std::vector<int> nw = switch_modes(mode, p, v, hf, lo, hi);
    if (nw == mode) {
      out.fixed = fixed;
      out.target = target;
      return out;
    }
    mode = nw;
  }
  out.p = gauss_seidel(W, vf, hf, lo, hi);  // a cycle (rare): the slow sure way
  out.fixed.clear();
  out.target.clear();
  return out;
}

// project_velocities(W, v_free, hf, v_low, v_high).
inline Vec project_velocities(const Mat& W, const Vec& v_free, const Vec& hf, const Vec& v_low,
                              const Vec& v_high, int max_iter = 50) {
  const int n = static_cast<int>(v_free.size());
  std::vector<char> active(n);
  for (int k = 0; k < n; ++k)
    active[k] = hf[k] > 0 || v_free[k] > v_high[k] || v_free[k] < v_low[k];
  Vec v = v_free;
  for (int it = 0; it < n + 1; ++it) {
    std::vector<int> idx;
    for (int k = 0; k < n; ++k)
      if (active[k]) idx.push_back(k);
    if (idx.empty()) return v_free;
    if (idx.size() == 1) {
      const int k = idx[0];
      const double w = W(k, k), v0 = v_free[k];
      const double lo = v_low[k], hi = v_high[k];
      const double vi = scalar(v0, hf[k] * w, lo, hi);
      v = v_free + W.col(k) * ((vi - v0) / w);
      if (vi == 0.0 || vi == lo || vi == hi) v[k] = vi;
    } else {
      const int m = static_cast<int>(idx.size());
      Mat Wc(m, m), Wn(n, m);
      Vec vc(m), hc(m), lc(m), uc(m);
      for (int c = 0; c < m; ++c) {
        Wn.col(c) = W.col(idx[c]);
        for (int r = 0; r < m; ++r) Wc(r, c) = W(idx[r], idx[c]);
        vc[c] = v_free[idx[c]];
        hc[c] = hf[idx[c]];
        lc[c] = v_low[idx[c]];
        uc[c] = v_high[idx[c]];
      }
      const ActiveSet s = active_set(Wc, vc, hc, lc, uc, max_iter);
      v = v_free + Wn * s.p;
      for (size_t r = 0; r < s.fixed.size(); ++r) v[idx[s.fixed[r]]] = s.target[r];
    }
    bool any_out = false;
    for (int k = 0; k < n; ++k) {
      if (!active[k] && (v[k] > v_high[k] || v[k] < v_low[k])) {
        active[k] = 1;
        any_out = true;
      }
    }
    if (!any_out) return v;
  }
  return v;
}

}  // namespace impulses
