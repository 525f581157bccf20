// `dservo plot RUN_DIR`: redraws a run's plot (q_d, q and e per joint) with tools/plot.py.
#include <sys/wait.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <memory>
#include <string>

#include "commands.hpp"
#include "run.hpp"

namespace dservo::tools {
namespace fs = std::filesystem;

int plot_run(const std::string& run_dir, bool quiet) {
  // Exit status: 0 drawn, 2 not a run folder (nothing to plot), 1 the plot itself failed.
  std::error_code ec;
  const fs::path dir(run_dir);
  const fs::path csv = dir / "telemetry.csv";
  if (!fs::is_directory(dir, ec)) {
    std::fprintf(stderr, "dservo plot: %s: %s\n", run_dir.c_str(),
                 fs::exists(dir, ec) ? "not a folder (give the run's folder, e.g. runs/NAME)" : "no such folder");
    return 2;
  }
  if (!fs::is_regular_file(csv, ec)) {
    std::fprintf(stderr,
                 "dservo plot: %s has no telemetry.csv: not the folder of a run (`dservo run SCENARIO --out %s` writes one)\n",
                 run_dir.c_str(), run_dir.c_str());
    return 2;
  }
  const std::string script = std::string(DSERVO_SOURCE_DIR) + "/tools/plot.py";
  const std::string png = (dir / "tracking.png").string();
  // Debian's interpreter, which python3-matplotlib installs into (a python3 earlier on PATH
  // may be another one without it).
  const std::string py = fs::exists("/usr/bin/python3", ec) ? "/usr/bin/python3" : "python3";
  const auto quote = [](const std::string& x) {  // single-quoted for the shell
    std::string q = "'";
    for (char ch : x) q += ch == '\'' ? std::string("'\\''") : std::string(1, ch);
    return q + "'";
  };
  const std::string cmd = py + " " + quote(script) + " " + quote(csv.string()) + " " + quote(png);
  const int st = std::system(cmd.c_str());
  // plot.py says what went wrong itself (exit 3: matplotlib missing, 2: the telemetry is bad).
  if (st != 0) {
    const int code = WIFEXITED(st) ? WEXITSTATUS(st) : -1;
    if (code == 2) return 2;
    if (code != 3) std::fprintf(stderr, "dservo plot: %s failed (status %d)\n", script.c_str(), code);
    return 1;
  }
  if (!quiet) std::fprintf(stderr, "plot: %s\n", png.c_str());
  return 0;
}


Runner add_plot_command(CLI::App& app) {
  auto dir = std::make_shared<std::string>();
  CLI::App* c = app.add_subcommand("plot", "Redraw the plot of a run (q_d, q and e per joint)");
  c->add_option("run_dir", *dir, "the run's folder (runs/NAME)")->required();
  return [dir] { return plot_run(*dir, false); };
}

}  // namespace dservo::tools
