// The centralized model-based feedforward, computed by the supervisor while it streams: for
// each knot, from the desired state of every joint of the arm, the torque offset (0x60B2, joint
// side) of each streamed joint, k_r d with d the coupling torque of (7) on the motor side:
//
//   k_r,i d_i = (B(q) q'')_i - b_ii q''_i + (C(q, q') q')_i + g_i(q)
//
// with host_sim's dynamics of the arm model (rotors included) and b_ii the average inertia, the
// part each joint's own loop compensates (its linear feedforward). It is what `dservo plan`
// writes off-line into the tables (sim::coupling_torque_Nm, the same terms): the joint divides
// the offset by its k_r and adds it as d at the motor. The joints of the arm the session does
// not stream stand at given positions (held by their brakes or their own loops).
#pragma once

#include <vector>

#include "dservo/sim/dynamics.hpp"
#include "dservo/sim/model.hpp"
#include "dservo/sim/types.hpp"
#include "dservo/supervisor/supervisor_core.hpp"

namespace dservo::supervisor {

class ModelFeedforward {
 public:
  // `joints`: the streamed joints (1..dof) in rank order; `others_q_rad`: every joint's
  // position (dof entries; the streamed joints' entries are not used).
  ModelFeedforward(const sim::ArmModel& model, std::vector<int> joints, const std::vector<double>& others_q_rad);
  // Sets row[r].torque_Nm from the desired states in the row.
  void fill(std::vector<Knot>& row) const;
  // d of (7), motor side, of every joint of the arm at a desired state (the plan's quantity).
  void coupling_Nm(const sim::JointVector& q, const sim::JointVector& qd, const sim::JointVector& qdd,
                   sim::JointVector& d_Nm) const;
  int dof() const { return model_.dof(); }

 private:
  sim::ArmModel model_;
  sim::Dynamics dyn_;
  sim::JointVector b_bar_;
  std::vector<int> joints_;
  sim::JointVector rest_q_;
};

}  // namespace dservo::supervisor
