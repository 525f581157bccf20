// The subcommands of dservo-sim. Each registers its options on the parent CLI11 app and
// returns a runner called after a successful parse. New modes (e.g. the bus process) are
// added the same way.
#pragma once

#include <CLI/CLI.hpp>
#include <functional>

namespace dservo::sim::cli {

using Runner = std::function<int()>;

/// `dynamics`: B, C(q,q̇)q̇, g and τ at one state.
Runner add_dynamics_command(CLI::App& app);
/// `drives`: per-joint motor data for gain design (R_a, k_t, k_v, G_v, I_m, k_r, b̄, I_T, T_m).
Runner add_drives_command(CLI::App& app);
/// `run`: the plant on a CAN bus, one emulated CiA 402 drive per driven joint.
Runner add_run_command(CLI::App& app);

}  // namespace dservo::sim::cli
