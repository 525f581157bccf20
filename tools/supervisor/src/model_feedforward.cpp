#include "dservo/supervisor/model_feedforward.hpp"

#include "dservo/sim/design.hpp"

namespace dservo::supervisor {

ModelFeedforward::ModelFeedforward(const sim::ArmModel& model, std::vector<int> joints,
                                   const std::vector<double>& others_q_rad)
    : model_(model),
      dyn_(model, sim::RotorTerms::kIncluded),
      b_bar_(sim::average_inertia_kg_m2(model)),
      joints_(std::move(joints)) {
  rest_q_ = sim::JointVector::Zero(model_.dof());
  for (int i = 0; i < model_.dof() && static_cast<std::size_t>(i) < others_q_rad.size(); ++i) {
    rest_q_(i) = others_q_rad[static_cast<std::size_t>(i)];
  }
}

void ModelFeedforward::coupling_Nm(const sim::JointVector& q, const sim::JointVector& qd,
                                   const sim::JointVector& qdd, sim::JointVector& d_Nm) const {
  sim::coupling_torque_Nm(dyn_, model_, q, qd, qdd, b_bar_, d_Nm);
}

void ModelFeedforward::fill(std::vector<Knot>& row) const {
  sim::JointVector q = rest_q_, qd = sim::JointVector::Zero(model_.dof()), qdd = qd, d;
  for (std::size_t r = 0; r < joints_.size() && r < row.size(); ++r) {
    const int i = joints_[r] - 1;
    q(i) = row[r].q_rad;
    qd(i) = row[r].qd_rad_s;
    qdd(i) = row[r].qdd_rad_s2;
  }
  coupling_Nm(q, qd, qdd, d);
  for (std::size_t r = 0; r < joints_.size() && r < row.size(); ++r) {
    const int i = joints_[r] - 1;
    row[r].torque_Nm = model_.joints[static_cast<std::size_t>(i)].drive.gear_ratio * d(i);
  }
}

}  // namespace dservo::supervisor
