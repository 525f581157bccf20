// The simulation step allocates nothing: checked two ways, with Eigen's runtime guard
// (this binary and its dservo_sim_nomalloc library are built with EIGEN_RUNTIME_NO_MALLOC; any
// Eigen heap allocation aborts while set_is_malloc_allowed(false)) and with the replaced
// global operator new of dservo_alloc_count, which counts every allocation.
#include <gtest/gtest.h>

#include "dservo/app/alloc_count.hpp"
#include "dservo/sim/dynamics.hpp"
#include "dservo/sim/plant.hpp"
#include "kdl_reference.hpp"

namespace {
int* volatile g_sink = nullptr;  // keeps the probe allocation observable
long news() {
  return dservo::alloc_count::total();  // the counting operator new of dservo_alloc_count
}
}  // namespace

namespace dservo::sim {
namespace {

#ifndef EIGEN_RUNTIME_NO_MALLOC
#error "this test must be built with EIGEN_RUNTIME_NO_MALLOC"
#endif

TEST(HotPath, PlantAdvanceAndDynamicsDoNotAllocate) {
  for (const char* file : {"puma560.yaml", "textbook-2link-payload.yaml"}) {
    const ArmModel m = load_model_file(test::model_path(file));
    Plant plant(m, PlantConfig{10, 3, 7});
    const Dynamics dyn(m, RotorTerms::kIncluded);
    // The ABA's multi-joint group path: the last motor on the base (it then groups all joints).
    ArmModel moved = m;
    moved.joints.back().drive.carrier_link = 0;
    const Dynamics grouped(moved, RotorTerms::kIncluded);
    Plant held(m, PlantConfig{10, 3, 7});
    held.set_locked_joints(0b01u);
    PlantConfig llt_config{10, 3, 7};
    llt_config.forward_dynamics = ForwardDynamics::kMassMatrix;
    Plant llt(m, llt_config);
    // Brakes: engaged on every joint, released on joint 1 at 2 ms (stick, slip and release
    // on the step).
    Plant braked(m, PlantConfig{10, 3, 7});
    braked.set_brakes((1u << m.dof()) - 1u);
    held.advance(1e-3);
    llt.advance(1e-3);
    braked.advance(1e-3);
    braked.command_brakes(((1u << m.dof()) - 1u) & ~1u);
    const int n = m.dof();
    JointVector q = JointVector::Constant(n, 0.2), qd = JointVector::Constant(n, 0.5);
    JointVector v = JointVector::Constant(n, 1.5), out(n), c(n), g(n);
    JointMatrix B;
    Payload p;
    p.mass_kg = 2.0;
    plant.schedule_payload_change(0.005, p);
    plant.advance(1e-3);  // warm-up outside the guarded window

    const long before = news();
    Eigen::internal::set_is_malloc_allowed(false);
    for (int k = 0; k < 20; ++k) {
      plant.set_command_voltages(v);
      plant.advance(1e-3);
      const Measurement& meas = plant.measure();
      const TrueState& truth = plant.true_state();
      (void)meas;
      (void)truth;
      dyn.terms(q, qd, B, c, g);
      dyn.inverse_dynamics(q, qd, qd, out);
      dyn.forward_dynamics(q, qd, v, out);
      dyn.forward_dynamics_aba(q, qd, v, out);
      dyn.forward_dynamics_aba(q, qd, v, 0b01u, out);
      dyn.forward_dynamics(q, qd, v, 0b01u, out);
      grouped.forward_dynamics_aba(q, qd, v, out);
      grouped.forward_dynamics_aba(q, qd, v, 0b10u, out);
      held.set_command_voltages(v);
      held.advance(1e-3);
      llt.set_command_voltages(v);
      llt.advance(1e-3);
      braked.set_command_voltages(v);
      braked.advance(1e-3);
      if (k == 10) braked.command_brakes(0u);
    }
    Eigen::internal::set_is_malloc_allowed(true);
    EXPECT_EQ(news() - before, 0) << file;
    EXPECT_TRUE(plant.true_state().payload_changed || plant.time_s() > 0.005);
  }
}

TEST(HotPath, CountingOperatorNewSeesAllocations) {
  // The counter works (otherwise the test above could not fail).
  const long before = news();
  g_sink = new int(3);
  delete g_sink;
  EXPECT_EQ(news() - before, 1);
}

}  // namespace
}  // namespace dservo::sim
