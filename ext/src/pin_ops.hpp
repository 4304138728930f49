// Thin wrappers around the Pinocchio algorithms the compiled loop calls.
//
// They live in their own translation units (pin_alg.cpp, pin_io.cpp) because those headers
// take minutes to compile; the loop's logic (loop.cpp and what it includes) then rebuilds in
// tens of seconds. The wrappers call Pinocchio exactly as the Python bindings do, so results
// are bit-identical to pin.<name>(...) from Python.
#pragma once
#include <string>

#include <Eigen/Core>

#include "pinocchio/multibody.hpp"

namespace ops {
using Model = pinocchio::Model;
using Data = pinocchio::Data;
using Vec = Eigen::VectorXd;
using Mat = Eigen::MatrixXd;
using Mat6x = Eigen::Matrix<double, 6, Eigen::Dynamic>;

// pinocchio::serialization::loadFromString / saveToString (pin.Model.saveToString's text).
void load_model(Model& model, const std::string& text);
std::string save_model(const Model& model);

// pin.aba(model, data, q, v, tau) (Convention.LOCAL, as the Python binding's default).
const Vec& aba(const Model& model, Data& data, const Vec& q, const Vec& v, const Vec& tau);
// pin.computeGeneralizedGravity(model, data, q).
const Vec& gravity(const Model& model, Data& data, const Vec& q);
// pin.rnea(model, data, q, v, a).
const Vec& rnea(const Model& model, Data& data, const Vec& q, const Vec& v, const Vec& a);
// pin.crba(model, data, q) (Convention.LOCAL, the Python default): M(q) in data.M, made
// symmetric as the Python binding returns it.
const Mat& crba(const Model& model, Data& data, const Vec& q);
// pin.computeMinverse(model, data, q): M(q)^-1 in data.Minv, made symmetric as in Python.
Mat minverse(const Model& model, Data& data, const Vec& q);  // a copy: data.Minv is row-major
// pin.computeFrameJacobian(model, data, q, frame, reference, J).
void frame_jacobian(const Model& model, Data& data, const Vec& q, pinocchio::FrameIndex frame,
                    pinocchio::ReferenceFrame reference, Mat6x& J);
// pin.forwardKinematics(model, data, q, v, a).
void forward_kinematics(const Model& model, Data& data, const Vec& q, const Vec& v,
                        const Vec& a);
// pin.updateFramePlacement(model, data, frame) (after forward_kinematics).
const pinocchio::SE3& update_frame_placement(const Model& model, Data& data,
                                             pinocchio::FrameIndex frame);
// pin.getFrameClassicalAcceleration(model, data, frame, reference) (after
// forward_kinematics with q, v, a).
pinocchio::Motion frame_classical_acceleration(const Model& model, const Data& data,
                                               pinocchio::FrameIndex frame,
                                               pinocchio::ReferenceFrame reference);
// pin.difference(model, q0, q1).
Vec difference(const Model& model, const Vec& q0, const Vec& q1);
}  // namespace ops
