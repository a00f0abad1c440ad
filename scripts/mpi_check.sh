#!/usr/bin/env bash
# The fluid on MPI ranks (docs/ranks.md), checked with mpirun: a build with `--features mpi` must give,
# on 2 and 3 MPI processes, the bytes that one rank gives (probes.csv and every particle output of the
# 2D dam break at dx = 4 mm to 0.1 s), and a checkpoint written on 2 processes must continue on 3 with
# the bits of the uninterrupted run. Oversubscribes the cores (CI has 2).
#
#   cargo build --release -p fluid-solver --features mpi && bash scripts/mpi_check.sh
set -euo pipefail
cd "$(dirname "$0")/.."
bin=${SPILLWAY_FLUID_SOLVER:-target/release/fluid-solver}
mpirun=(mpirun --oversubscribe)
# Open MPI refuses to start as root unless told it may (CI containers run as root).
[ "$(id -u)" = 0 ] && mpirun+=(--allow-run-as-root)
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
args=(cases/dam_break_2d.toml --set fluid.dx=0.004 --checkpoint-every 0.05)

run() { # output folder, MPI processes (0: no mpirun), then extra arguments of `run`
  local out=$1 np=$2
  shift 2
  local launch=("$bin")
  [ "$np" = 0 ] || launch=("${mpirun[@]}" -np "$np" "$bin")
  "${launch[@]}" run "${args[@]}" --out "$tmp/$out" "$@" >"$tmp/$out.log" 2>&1 || {
    cat "$tmp/$out.log"
    echo "FAILED: ${launch[*]} run ${args[*]} $* ($out)"
    exit 1
  }
}

run one 0 --end-time 0.1 --ranks 1
run np2 2 --end-time 0.1
run np3 3 --end-time 0.1
run restart 2 --end-time 0.05
run restart 3 --end-time 0.1 --restart latest

grep -q '"backend": "cpu on 3 ranks' "$tmp/np3/summary.json" || {
  echo "FAILED: np3 did not run on 3 ranks"
  exit 1
}
n=$(ls "$tmp/one/fluid" | wc -l)
[ "$n" = 11 ] || { echo "FAILED: $n particle outputs, expected 11"; exit 1; }
for other in np2 np3 restart; do
  cmp "$tmp/one/probes.csv" "$tmp/$other/probes.csv"
  for f in "$tmp/one/fluid/"*.vtu; do
    cmp "$f" "$tmp/$other/fluid/$(basename "$f")"
  done
  grep -q '"status": "completed"' "$tmp/$other/summary.json"
done
echo "mpi_check: 2 and 3 MPI ranks and a restart from 2 onto 3 wrote the bytes of one rank ($n outputs)"
