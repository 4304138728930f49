// The Pinocchio algorithms of the compiled loop; see pin_ops.hpp.
#include "pin_ops.hpp"

#include "pinocchio/algorithm/aba.hpp"
#include "pinocchio/algorithm/crba.hpp"
#include "pinocchio/algorithm/frames.hpp"
#include "pinocchio/algorithm/jacobian.hpp"
#include "pinocchio/algorithm/joint-configuration.hpp"
#include "pinocchio/algorithm/kinematics.hpp"
#include "pinocchio/algorithm/rnea.hpp"
#include "pinocchio/multibody.hpp"

namespace ops {
const Vec& aba(const Model& model, Data& data, const Vec& q, const Vec& v, const Vec& tau) {
  return pinocchio::aba(model, data, q, v, tau, pinocchio::Convention::LOCAL);
}
const Vec& gravity(const Model& model, Data& data, const Vec& q) {
  return pinocchio::computeGeneralizedGravity(model, data, q);
}
const Vec& rnea(const Model& model, Data& data, const Vec& q, const Vec& v, const Vec& a) {
  return pinocchio::rnea(model, data, q, v, a);
}
const Mat& crba(const Model& model, Data& data, const Vec& q) {
  pinocchio::crba(model, data, q, pinocchio::Convention::LOCAL);
  data.M.triangularView<Eigen::StrictlyLower>() =
      data.M.transpose().triangularView<Eigen::StrictlyLower>();
  return data.M;
}
Mat minverse(const Model& model, Data& data, const Vec& q) {
  pinocchio::computeMinverse(model, data, q);
  Mat W = data.Minv;
  W.triangularView<Eigen::StrictlyLower>() = W.transpose().triangularView<Eigen::StrictlyLower>();
  return W;
}
void frame_jacobian(const Model& model, Data& data, const Vec& q, pinocchio::FrameIndex frame,
                    pinocchio::ReferenceFrame reference, Mat6x& J) {
  pinocchio::computeFrameJacobian(model, data, q, frame, reference, J);
}
void forward_kinematics(const Model& model, Data& data, const Vec& q, const Vec& v,
                        const Vec& a) {
  pinocchio::forwardKinematics(model, data, q, v, a);
}
const pinocchio::SE3& update_frame_placement(const Model& model, Data& data,
                                             pinocchio::FrameIndex frame) {
  return pinocchio::updateFramePlacement(model, data, frame);
}
pinocchio::Motion frame_classical_acceleration(const Model& model, const Data& data,
                                               pinocchio::FrameIndex frame,
                                               pinocchio::ReferenceFrame reference) {
  return pinocchio::getFrameClassicalAcceleration(model, data, frame, reference);
}
Vec difference(const Model& model, const Vec& q0, const Vec& q1) {
  return pinocchio::difference(model, q0, q1);
}
}  // namespace ops
