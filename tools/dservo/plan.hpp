// The scenario's joint trajectories (driven joints follow theirs, the others hold) and the
// off-line planner of the coupling torque (7).
#pragma once

#include <string>
#include <vector>

#include "dservo/sim/types.hpp"
#include "dservo/trajectory/trajectory.hpp"
#include "scenario.hpp"

namespace dservo::tools {

class JointTrajectories {
 public:
  JointTrajectories(const Scenario& s, int dof);
  trajectory::Sample<double> joint(int index, double t) const;  // 0-based joint index
  void at(double t, sim::JointVector& q, sim::JointVector& qd, sim::JointVector& qdd) const;

 private:
  struct Entry {
    int index = 0;
    bool trapezoid = false;
    trajectory::Quintic<double> quintic;
    trajectory::Trapezoid<double> trap;
  };
  int dof_;
  std::vector<double> hold_;
  std::vector<Entry> entries_;
};

// Writes <out>/<name>-joint<j>-coupling.csv ("t_s,d_Nm", one row per control period from 0 to
// the scenario's duration); returns the paths in the order of s.joints.
std::vector<std::string> write_coupling_tables(const Scenario& s, const std::string& out_dir);
// Writes the scenario's driven joints' trajectories as a stream file of `dservo stream`
// (tools/supervisor stream_file.hpp), a knot every knot_period_ms from 0 to the duration, full
// precision; with_torque adds tau{j}_Nm = k_r d of (7) as the plan computes it. Returns path.
std::string write_stream_file(const Scenario& s, const std::string& path, int knot_period_ms, bool with_torque);

}  // namespace dservo::tools
