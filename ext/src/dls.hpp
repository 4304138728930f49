// The damping rule of damped least squares (mappings.DampedLeastSquares.damping_squared)
// for the compiled loop: a fixed lambda, or one that grows only near singularities.
//   "manipulability": lambda^2 = lambda_max^2 (1 - w / w0)^2 if w < w0 else 0, w = sqrt(det G)
//   "sigma":          lambda^2 = lambda_max^2 (1 - (s / eps)^2) if s < eps else 0,
//                     s = sqrt(max(eig_min(G), 0))
// G is the smaller Gram matrix (J J^T or J^T J).
#pragma once
#include <algorithm>
#include <cmath>

#include <Eigen/Core>
#include <Eigen/Eigenvalues>
#include <Eigen/LU>

namespace dls {
enum Rule { kFixed = 0, kManipulability = 1, kSigma = 2 };

struct Damping {
  int rule = kFixed;
  double lam_max = 0.01, threshold = 0.0;
  double last = 0.01;  // lambda of the last call (DampedLeastSquares.last_damping)

  double squared(const Eigen::MatrixXd& G) {
    const double lam2 = lam_max * lam_max;
    double out = lam2;
    if (rule == kManipulability) {
      const double w = std::sqrt(std::max(G.determinant(), 0.0));
      const double r = 1.0 - w / threshold;
      out = w < threshold ? lam2 * (r * r) : 0.0;
    } else if (rule == kSigma) {
      Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(G, Eigen::EigenvaluesOnly);
      const double s = std::sqrt(std::max(eig.eigenvalues()[0], 0.0));
      const double r = s / threshold;
      out = s < threshold ? lam2 * (1.0 - r * r) : 0.0;
    }
    last = std::sqrt(out);
    return out;
  }
};
}  // namespace dls
