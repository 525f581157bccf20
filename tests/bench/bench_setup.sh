# The start every benchmark script here shares; sourced, not run:
#   source "$(dirname "$0")/bench_setup.sh"
#   bench_setup NAME BUILD_DIR [PROGRAM...]
# After it the shell is at the repository's top and these are set:
#   build   BUILD_DIR (the script's own argument; build/release when empty)
#   dservo  the build's dservo (with it, the simulator, firmware and broker it runs)
#   work    a scratch folder /tmp/dservo-NAME.XXXXXX, removed at exit (bench_keep keeps it)
# dservo and each PROGRAM (a path below the build, named as its CMake target) must be built:
# if one is not, the script stops with exit 2 naming the targets to build, before anything is
# measured. Last, it prints the machine line: cores, CPU, time and load.

# The load average over 1, 5 and 15 minutes.
load() { cut -d' ' -f1-3 /proc/loadavg; }

# Keep the scratch folder (a failed run's outputs) and say where it is.
bench_keep() {
  trap - EXIT
  echo "   (runs kept in $work)"
}

bench_setup() {
  local name=$1 p missing=()
  cd "$(dirname "${BASH_SOURCE[0]}")/../.."
  build=${2:-build/release}
  shift 2
  dservo=$build/tools/dservo/dservo
  for p in tools/dservo/dservo "$@"; do
    [[ -x $build/$p ]] || missing+=("${p##*/}")
  done
  if ((${#missing[@]} > 0)); then
    echo "$name: not built in $build: ${missing[*]} (cmake --build $build --target ${missing[*]})" >&2
    exit 2
  fi
  work=$(mktemp -d "/tmp/dservo-$name.XXXXXX")
  trap 'rm -rf "$work"' EXIT
  echo "machine: $(nproc) cores, $(lscpu | sed -n 's/^Model name: *//p'), $(date -u '+%F %H:%M UTC'), load $(load)"
}
