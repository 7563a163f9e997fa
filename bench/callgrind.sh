#!/usr/bin/env bash
# Instructions per call, stable on a noisy machine: runs bench's callgrind_driver under
# valgrind --tool=callgrind with COUNT calls and with 0 calls (same setup), and prints
# (Ir(COUNT) - Ir(0)) / COUNT. With --annotate, also the hottest functions of the COUNT run.
#   bench/callgrind.sh [--build DIR] [--count N] [--annotate] [SCENARIO...]
# DIR is a build with -DMANREG_BUILD_BENCH=ON (default: build/bench next to this script's repo).
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
build=$root/build/bench
count=20000
annotate=0
scenarios=()
while [ $# -gt 0 ]; do
  case "$1" in
    --build) build=$2; shift 2 ;;
    --count) count=$2; shift 2 ;;
    --annotate) annotate=1; shift ;;
    -h|--help) sed -n 2,6p "$0"; exit 0 ;;
    *) scenarios+=("$1"); shift ;;
  esac
done
[ ${#scenarios[@]} -gt 0 ] || scenarios=(warm_circle warm_figure8 warm_turn warm_sim_circle warm_sim_figure8 global_circle_10000 global_figure8_10000
  controller_tracking_circle controller_regulation_circle simulator_circle fly_clock fly_projection fly_update_law)
driver=$build/bench/callgrind_driver
[ -x "$driver" ] || { echo "no $driver: build with tools/dev-build $build -DMANREG_BUILD_BENCH=ON" >&2; exit 1; }
command -v valgrind >/dev/null || { echo "valgrind not found (apt-get install valgrind)" >&2; exit 1; }
export MANREG_DATA_DIR=${MANREG_DATA_DIR:-$root/tests/data/crazyswarm}
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT

total_ir() {  # the "summary:" / "totals:" line of a callgrind output file
  awk '/^(summary|totals):/ {print $2; exit}' "$1"
}

printf '%-32s %10s %14s\n' scenario calls "Ir per call"
for s in "${scenarios[@]}"; do
  n=$count
  case "$s" in
    global_*) n=$((count / 20 > 0 ? count / 20 : 1)) ;;  # a scan is ~100k Ir
    fly_*) n=$((count / 5000 > 0 ? count / 5000 : 1)) ;;  # a 20 s flight is ~40M Ir
  esac
  valgrind --tool=callgrind --callgrind-out-file="$out/$s.0" "$driver" "$s" 0 >/dev/null 2>&1
  valgrind --tool=callgrind --callgrind-out-file="$out/$s.n" "$driver" "$s" "$n" >/dev/null 2>&1
  ir0=$(total_ir "$out/$s.0")
  irn=$(total_ir "$out/$s.n")
  printf '%-32s %10d %14.1f\n' "$s" "$n" "$(echo "($irn - $ir0) / $n" | bc -l)"
  if [ $annotate = 1 ]; then
    # Inside the timed loop only (the driver's timed_* functions), self cost per function.
    valgrind --tool=callgrind --toggle-collect='*timed_*' --callgrind-out-file="$out/$s.t" \
      "$driver" "$s" "$n" >/dev/null 2>&1
    callgrind_annotate --inclusive=no "$out/$s.t" 2>/dev/null | sed -n '/^Ir/,$p' | sed -n '4,20p' |
      sed -E 's/\(manreg::Projector const&[^)]*\)|\[[^]]*\]//g' | cut -c1-150
    echo
  fi
done
