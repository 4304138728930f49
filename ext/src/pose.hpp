// Task rows with orientation: the task coordinates x(q) and the task error xa (-) xb of
// taskspace/tasks.py (TaskRows) and taskspace/_arm_kinematics.py (_task_coordinates), for
// any selection of rows 0-5 of [v; w].
//
//   x = [p; log3(R)][rows]                              (the pose's rotation vector)
//   e = xa - xb, and for the angular rows:
//     all three:  e[ang] = log3(exp3(xa[ang]) exp3(xb[ang])^T)   (ang in axis order x, y, z)
//     only some:  e[ang] = (e[ang] + pi) mod 2 pi - pi          (numpy's floor modulo)
// The controller's error of every period and, after the run, the logged error
// x_des (-) x of every sample (differences) come from the same kernel.
#pragma once
#include <cmath>
#include <vector>

#include <Eigen/Core>

#include "pinocchio/spatial.hpp"  // log3, exp3 (src/spatial/explog.hxx), SE3

namespace pose {

class TaskRows {
 public:
  // rows: distinct indices 0-5 into [vx, vy, vz, wx, wy, wz] (the Python side checked them).
  void load(const Eigen::VectorXi& rows) {
    rows_ = rows;
    angular_.clear();
    order_[0] = order_[1] = order_[2] = -1;
    for (int r = 0; r < rows.size(); ++r) {
      if (rows[r] >= 3) {
        angular_.push_back(r);
        order_[rows[r] - 3] = r;
      }
    }
    full_ = angular_.size() == 3;
  }

  bool has_angular() const { return !angular_.empty(); }

  // x = [p; log3(R)][rows] of the placement M (log3 only when a row needs it).
  void coordinates(const pinocchio::SE3& M, Eigen::VectorXd& x) const {
    Eigen::Matrix<double, 6, 1> full;
    full.head<3>() = M.translation();
    if (has_angular()) full.tail<3>() = pinocchio::log3(M.rotation());
    for (int r = 0; r < rows_.size(); ++r) x[r] = full[rows_[r]];
  }

  // The measured x if its entries sum to a finite number (the dropout test of
  // _controller_sense.Sensing._kinematics), else the model's x of the placement M, written
  // into fk (sized to the rows; no copy of x, no allocation per period).
  const Eigen::VectorXd& measured_or_model(const Eigen::VectorXd& x, const pinocchio::SE3& M,
                                           Eigen::VectorXd& fk) const {
    double sum = 0.0;
    for (int r = 0; r < x.size(); ++r) sum += x[r];
    if (std::isfinite(sum)) return x;
    fk.resize(rows_.size());
    coordinates(M, fk);
    return fk;
  }

  // e = xa (-) xb (TaskRows.difference).
  void difference(const Eigen::VectorXd& xa, const Eigen::VectorXd& xb,
                  Eigen::VectorXd& e) const {
    e = xa - xb;
    if (full_) {
      Eigen::Vector3d ta, tb;
      for (int j = 0; j < 3; ++j) {
        ta[j] = xa[order_[j]];
        tb[j] = xb[order_[j]];
      }
      const Eigen::Matrix3d Ra = pinocchio::exp3(ta), Rb = pinocchio::exp3(tb);
      Eigen::Matrix3d Rab;  // Ra Rb^T as numpy's matmul (OpenBLAS dgemm) rounds it
      for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j)
          Rab(i, j) = std::fma(Ra(i, 2), Rb(j, 2), std::fma(Ra(i, 1), Rb(j, 1), Ra(i, 0) * Rb(j, 0)));
      const Eigen::Vector3d w = pinocchio::log3(Rab);
      for (int j = 0; j < 3; ++j) e[order_[j]] = w[j];
    } else {
      const double two_pi = 2.0 * M_PI;
      for (int r : angular_) e[r] = floor_mod(e[r] + M_PI, two_pi) - M_PI;
    }
  }

  // The logged task error of the first n samples, row k = xa.row(k) (-) xb.row(k)
  // (taskspace.simulate_log._task_errors): xa the references, xb the true task positions.
  template <typename RowMatrix>
  RowMatrix differences(const RowMatrix& xa, const RowMatrix& xb, int n) const {
    RowMatrix out(n, xa.cols());
    Eigen::VectorXd a, b, e;
    for (int k = 0; k < n; ++k) {
      a = xa.row(k).transpose();
      b = xb.row(k).transpose();
      difference(a, b, e);
      out.row(k) = e.transpose();
    }
    return out;
  }

 private:
  // numpy's float remainder: the sign of the divisor (+0 for an exact multiple).
  static double floor_mod(double a, double b) {
    double mod = std::fmod(a, b);
    if (mod != 0.0) {
      if ((b < 0) != (mod < 0)) mod += b;
    } else {
      mod = std::copysign(0.0, b);
    }
    return mod;
  }

  Eigen::VectorXi rows_;
  std::vector<int> angular_;  // positions of the angular rows in the task vector
  int order_[3] = {-1, -1, -1};  // position of the row of axis x, y, z (-1: not a task row)
  bool full_ = false;
};

}  // namespace pose
