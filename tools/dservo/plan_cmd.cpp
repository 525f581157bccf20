// `dservo plan SCENARIO`: the centralized, model-based feedforward of the paper's last
// remark, computed off-line: the coupling torque d of (7) along the scenario's trajectories,
// one table per driven joint, which that joint's firmware loads at start-up (at run time no
// joint reads another's data).
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>

#include <fmt/format.h>

#include "commands.hpp"
#include "config.hpp"
#include "plan.hpp"
#include "dservo/sim/design.hpp"
#include "dservo/sim/dynamics.hpp"
#include "dservo/sim/model.hpp"
#include "dservo/trajectory/trajectory.hpp"

namespace dservo::tools {

JointTrajectories::JointTrajectories(const Scenario& s, int dof) : dof_(dof) {
  if (!s.initial_q_rad.empty() && static_cast<int>(s.initial_q_rad.size()) != dof) {
    throw ScenarioError(fmt::format("{}: initial_q_rad has {} entries, the model has {} joints", s.file,
                                    s.initial_q_rad.size(), dof));
  }
  hold_.assign(static_cast<std::size_t>(dof), 0.0);
  for (int i = 0; i < dof; ++i) {
    if (!s.initial_q_rad.empty()) hold_[static_cast<std::size_t>(i)] = s.initial_q_rad[static_cast<std::size_t>(i)];
  }
  for (const JointSpec& j : s.joints) {
    if (j.joint > dof) {
      throw ScenarioError(fmt::format("{}: joints: joint {} does not exist (the model has {})", s.file, j.joint, dof));
    }
    Entry e;
    e.index = j.joint - 1;
    const TrajectorySpec& t = j.trajectory;
    trajectory::Status st;
    if (t.type == "trapezoid") {
      e.trapezoid = true;
      st = trajectory::Trapezoid<double>::make(t.q0_rad, t.q1_rad, t.t0_s, t.duration_s, t.cruise_rad_s, e.trap);
    } else {
      st = trajectory::Quintic<double>::make(t.q0_rad, t.q1_rad, t.t0_s, t.duration_s, e.quintic);
    }
    if (st != trajectory::Status::kOk) {
      throw ScenarioError(fmt::format("{}: joint {}: trajectory refused (status {})", s.file, j.joint, static_cast<int>(st)));
    }
    entries_.push_back(e);
  }
}

trajectory::Sample<double> JointTrajectories::joint(int index, double t) const {
  for (const Entry& e : entries_) {
    if (e.index == index) return e.trapezoid ? e.trap.at(t) : e.quintic.at(t);
  }
  trajectory::Sample<double> s;
  s.q = hold_[static_cast<std::size_t>(index)];
  return s;
}

void JointTrajectories::at(double t, sim::JointVector& q, sim::JointVector& qd, sim::JointVector& qdd) const {
  q.resize(dof_);
  qd.resize(dof_);
  qdd.resize(dof_);
  for (int i = 0; i < dof_; ++i) {
    const auto s = joint(i, t);
    q(i) = s.q;
    qd(i) = s.qd;
    qdd(i) = s.qdd;
  }
}

std::vector<std::string> write_coupling_tables(const Scenario& s, const std::string& out_dir) {
  const sim::ArmModel model = sim::load_model_file(s.model);
  const sim::Dynamics dyn(model, sim::RotorTerms::kIncluded);
  const sim::JointVector b_bar = sim::average_inertia_kg_m2(model);
  const JointTrajectories traj(s, model.dof());
  std::filesystem::create_directories(out_dir);
  std::vector<std::ofstream> files;
  std::vector<std::string> paths;
  for (const JointSpec& j : s.joints) {
    const std::string p = (std::filesystem::path(out_dir) / fmt::format("{}-joint{}-coupling.csv", s.name, j.joint)).string();
    files.emplace_back(p);
    if (!files.back()) throw ScenarioError("cannot write " + p);
    files.back() << "# d of (7), motor side, planned from " << s.model << " along " << s.file << "\n";
    files.back() << "t_s,d_Nm\n";
    paths.push_back(p);
  }
  sim::JointVector q, qd, qdd, d;
  const auto n = static_cast<long>(std::llround(s.duration_s / s.period_s));
  for (long k = 0; k <= n; ++k) {
    const double t = static_cast<double>(k) * s.period_s;
    traj.at(t, q, qd, qdd);
    sim::coupling_torque_Nm(dyn, model, q, qd, qdd, b_bar, d);
    for (std::size_t i = 0; i < s.joints.size(); ++i) {
      // The firmware's table reader takes |d| <= 1e4 N m: a planned torque beyond it is this
      // scenario's problem, reported here and not as a refused table at start-up.
      const double dj = d(s.joints[i].joint - 1);
      if (!app::range::kDisturbance_Nm.contains(dj)) {
        throw ScenarioError(fmt::format("{}: joints[{}]: the planned coupling torque of joint {} at t = {} s is {} N m, outside the firmware's table range [{}, {}] N m",
                                        s.file, i, s.joints[i].joint, t, dj, app::range::kDisturbance_Nm.lo, app::range::kDisturbance_Nm.hi));
      }
    }
    for (std::size_t i = 0; i < s.joints.size(); ++i) {
      files[i] << fmt::format("{:.6f},{:.9g}\n", t, d(s.joints[i].joint - 1));
    }
  }
  return paths;
}

std::string write_stream_file(const Scenario& s, const std::string& path, int knot_period_ms, bool with_torque) {
  const sim::ArmModel model = sim::load_model_file(s.model);
  const sim::Dynamics dyn(model, sim::RotorTerms::kIncluded);
  const sim::JointVector b_bar = sim::average_inertia_kg_m2(model);
  const JointTrajectories traj(s, model.dof());
  const std::filesystem::path parent = std::filesystem::path(path).parent_path();
  if (!parent.empty()) std::filesystem::create_directories(parent);
  std::ofstream f(path);
  if (!f) throw ScenarioError("cannot write " + path);
  f << "# the knots of " << s.file << " every " << knot_period_ms << " ms"
    << (with_torque ? std::string(", with the torque offset k_r d of (7) planned from ") + s.model : std::string())
    << "\n";
  f << "t_s";
  for (const JointSpec& j : s.joints) {
    f << fmt::format(",q{0}_rad,qd{0}_rad_s,qdd{0}_rad_s2", j.joint);
    if (with_torque) f << fmt::format(",tau{}_Nm", j.joint);
  }
  f << "\n";
  sim::JointVector q, qd, qdd, d;
  const double period = knot_period_ms * 1e-3;
  const auto n = static_cast<long>(std::floor(s.duration_s / period + 1e-9));
  for (long k = 0; k <= n; ++k) {
    const double t = static_cast<double>(k) * period;
    traj.at(t, q, qd, qdd);
    if (k == 0 || k == n) {  // the stream begins and ends at rest: the trajectories' own ends
      for (const JointSpec& j : s.joints) {
        if (qd(j.joint - 1) != 0 || qdd(j.joint - 1) != 0) {
          throw ScenarioError(fmt::format("{}: joint {} is moving at t = {} s: a stream begins and ends at rest "
                                          "(its trajectory must lie within 0 .. duration_s)", s.file, j.joint, t));
        }
      }
    }
    if (with_torque) sim::coupling_torque_Nm(dyn, model, q, qd, qdd, b_bar, d);
    f << fmt::format("{:.6f}", t);
    for (const JointSpec& j : s.joints) {
      const int i = j.joint - 1;
      f << fmt::format(",{:.17g},{:.17g},{:.17g}", q(i), qd(i), qdd(i));
      if (with_torque) f << fmt::format(",{:.17g}", model.joints[static_cast<std::size_t>(i)].drive.gear_ratio * d(i));
    }
    f << "\n";
  }
  return path;
}

Runner add_plan_command(CLI::App& app) {
  struct Args {
    std::string scenario, out = "runs/plan", stream;
    int knot_period_ms = 4;
    bool with_torque = false;
  };
  auto a = std::make_shared<Args>();
  CLI::App* c = app.add_subcommand("plan", "Plan the model-based feedforward: d of (7) along a scenario, one table per joint");
  c->add_option("scenario", a->scenario, "scenario file (host_sim/scenarios/*.yaml)")->required();
  c->add_option("--out", a->out, "folder for the tables (default runs/plan)");
  c->add_option("--stream", a->stream, "write the scenario's trajectories as a stream file for `dservo stream` instead");
  c->add_option("--knot-period-ms", a->knot_period_ms, "with --stream: ms between knots (a divisor of 240)")
      ->check(CLI::Range(1, 240));
  c->add_flag("--with-torque", a->with_torque, "with --stream: add the planned torque offsets k_r d (tau{j}_Nm)");
  return [a] {
    try {
      const Scenario s = load_scenario(a->scenario);
      if (!a->stream.empty()) {
        if (240 % a->knot_period_ms != 0) {
          std::fprintf(stderr, "dservo plan: --knot-period-ms: %d must divide 240\n", a->knot_period_ms);
          return 2;
        }
        std::printf("%s\n", write_stream_file(s, a->stream, a->knot_period_ms, a->with_torque).c_str());
        return 0;
      }
      for (const std::string& p : write_coupling_tables(s, a->out)) std::printf("%s\n", p.c_str());
      return 0;
    } catch (const ScenarioError& e) {
      std::fprintf(stderr, "dservo plan: %s\n", e.what());
      return 2;
    } catch (const std::exception& e) {
      std::fprintf(stderr, "dservo plan: %s\n", e.what());
      return 2;
    }
  };
}

}  // namespace dservo::tools
