// The per-sample measures of the true arm's task Jacobian J (the task rows of the frame
// Jacobian, LOCAL_WORLD_ALIGNED; m x nv), as taskspace/simulate_log.py
// (_TaskKinematics._reduce) computes them for the log:
//
//   det_j          = det J                         (square J only, else NaN)
//   manipulability = sqrt(max(det(J J^T), 0))      (Yoshikawa; det by LU, as np.linalg.det;
//                                                   0 when m > nv: rank J <= nv < m)
//   condition      = sqrt(lambda_max / max(lambda_min, 0)) = sigma_max / sigma_min,
//                    lambda the eigenvalues of J J^T (of J^T J when m > nv: its nonzero
//                    part), infinity when not finite (a 2 x 2 one in closed form, to the
//                    same accuracy ~eps lambda_max on lambda_min)
//
// One sample at a time, into preallocated per-sample arrays (no heap allocation per sample:
// the Gram matrix is at most 6 x 6).
#pragma once
#include <algorithm>
#include <cmath>
#include <limits>

#include <Eigen/Core>
#include <Eigen/Eigenvalues>
#include <Eigen/LU>

namespace measures {

class Log {
 public:
  using Gram = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, 6, 6>;

  // n samples of a task with the frame-Jacobian rows `rows` on an arm with nv joints.
  void load(int n, const Eigen::VectorXi& rows, int nv) {
    rows_ = rows;
    m_ = static_cast<int>(rows.size());
    square_ = m_ == nv;
    wide_ = m_ > nv;
    const double nan = std::numeric_limits<double>::quiet_NaN();
    det_j_ = Eigen::VectorXd::Constant(n, nan);
    manipulability_ = Eigen::VectorXd::Constant(n, nan);
    condition_ = Eigen::VectorXd::Constant(n, nan);
    J_.resize(m_, nv);
    const int k = wide_ ? nv : m_;
    small_.resize(k, k);
    eig_ = Eigen::SelfAdjointEigenSolver<Gram>(k);
  }

  // The measures of sample k from its 6 x nv frame Jacobian.
  template <typename Frame>
  void record(int k, const Frame& J6) {
    for (int r = 0; r < m_; ++r) J_.row(r) = J6.row(rows_[r]);
    if (square_) det_j_[k] = lu_.compute(J_).determinant();
    if (wide_) {  // rank J <= nv < m: det(J J^T) = 0 exactly
      manipulability_[k] = 0.0;
      small_.noalias() = J_.transpose() * J_;
    } else {
      small_.noalias() = J_ * J_.transpose();
      manipulability_[k] = std::sqrt(std::max(lu_.compute(small_).determinant(), 0.0));
    }
    double lam_min, lam_max;
    if (small_.rows() == 2) {
      two_by_two(small_(0, 0), small_(1, 1), small_(1, 0), lam_min, lam_max);
    } else {
      eig_.compute(small_, Eigen::EigenvaluesOnly);
      const auto& lam = eig_.eigenvalues();  // ascending, as numpy's eigvalsh
      lam_min = lam[0];
      lam_max = lam[lam.size() - 1];
    }
    const double kappa = std::sqrt(lam_max / std::max(lam_min, 0.0));
    condition_[k] = std::isfinite(kappa) ? kappa : std::numeric_limits<double>::infinity();
  }

  // The eigenvalues of the symmetric [[a, b], [b, c]] in closed form, as accurate as an
  // eigen-solver's: lambda_max = (a + c + sqrt((a - c)^2 + 4 b^2)) / 2 (no cancellation for
  // a Gram matrix, a, c >= 0) and lambda_min = (a c - b^2) / lambda_max, whose error is
  // ~eps lambda_max, as an iterative solver's.
  static void two_by_two(double a, double c, double b, double& lam_min, double& lam_max) {
    const double d = a - c;
    lam_max = 0.5 * (a + c + std::sqrt(d * d + 4.0 * b * b));
    lam_min = lam_max > 0.0 ? (a * c - b * b) / lam_max : 0.0;
  }

  const Eigen::VectorXd& det_j() const { return det_j_; }
  const Eigen::VectorXd& manipulability() const { return manipulability_; }
  const Eigen::VectorXd& condition() const { return condition_; }

 private:
  Eigen::VectorXi rows_;
  int m_ = 0;
  bool square_ = false, wide_ = false;
  Eigen::VectorXd det_j_, manipulability_, condition_;
  Eigen::MatrixXd J_;
  Gram small_;  // J J^T, or J^T J when m > nv
  Eigen::PartialPivLU<Gram> lu_;
  Eigen::SelfAdjointEigenSolver<Gram> eig_;
};

}  // namespace measures
