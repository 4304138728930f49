// Model hand-over (pin.Model.saveToString text); see pin_ops.hpp.
#include "pin_ops.hpp"

#include "pinocchio/multibody.hpp"
#include "pinocchio/serialization.hpp"

namespace ops {
void load_model(Model& model, const std::string& text) {
  pinocchio::serialization::loadFromString(model, text);
}
std::string save_model(const Model& model) { return pinocchio::serialization::saveToString(model); }
}  // namespace ops
