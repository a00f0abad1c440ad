#!/usr/bin/env bash
# The fluid on MPI ranks (docs/ranks.md), checked with mpirun: a build with `--features mpi` must give,
# on 2 and 3 MPI processes, the bytes that one rank gives (probes.csv and every particle output of the
# 2D dam break at dx = 4 mm to 0.1 s), and a checkpoint written on 2 processes must continue on 3 with
# the bits of the uninterrupted run. Coupled: the rubber gate at 2.5 mm to 0.02 s with the fluid
# participant started by the coupler through `coupling.fluid_launcher = ["mpirun", ..., "-np", "2"]`
# must give the bytes of the fluid on one rank (the merged and both participants' probes), its particle
# outputs in one VTU piece per rank (`--pieces`); a rank
# killed mid-run must end the run with the coupler's message, no process and no shared memory left.
# Oversubscribes the cores (CI has 2).
#
#   cargo build --release --workspace --features fluid-solver/mpi && bash scripts/mpi_check.sh
set -euo pipefail
cd "$(dirname "$0")/.."
bin=${SPILLWAY_FLUID_SOLVER:-target/release/fluid-solver}
coupler=${SPILLWAY_COUPLER:-target/release/coupler}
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

# The coupled gate, the fluid an MPI job started by the coupler (the launcher key, as a TOML array).
launcher=$(printf '"%s", ' "${mpirun[@]}" -np 2)
launcher="coupling.fluid_launcher=[${launcher%, }]"
gate=(cases/rubber_gate_2d.toml --set fluid.dx=0.0025 --set solid.dx=0.0025)
coupled() { # output folder, then extra arguments of `coupler run`
  local out=$1
  shift
  "$coupler" run "${gate[@]}" --out "$tmp/$out" "$@" >"$tmp/$out.log" 2>&1 || {
    cat "$tmp/$out.log"
    echo "FAILED: coupler run ${gate[*]} $* ($out)"
    exit 1
  }
}
coupled gate1 --end-time 0.02 --set 'coupling.fluid_args=["--ranks", "1"]'
coupled gate2 --end-time 0.02 --set "$launcher" --set 'coupling.fluid_args=["--pieces"]'
grep -q '"backend": "cpu on 2 ranks' "$tmp/gate2/fluid/summary.json" || {
  echo "FAILED: the coupled fluid did not run on 2 ranks"
  exit 1
}
# each particle output in one piece per rank, the PVD listing the .pvtu files
n=$(grep -c '\.pvtu"' "$tmp/gate2/fluid/fluid.pvd" || true)
[ "$n" = 3 ] && [ -f "$tmp/gate2/fluid/fluid/fluid_00002_r1.vtu" ] || {
  echo "FAILED: $n .pvtu outputs in the coupled fluid's PVD, expected 3"
  exit 1
}
for f in probes.csv fluid/probes.csv solid/probes.csv; do
  cmp "$tmp/gate1/$f" "$tmp/gate2/$f"
done

# A rank killed mid-run: the coupler ends the run, naming the fluid; nothing is left running and no
# shared memory (iceoryx2's or Open MPI's) is left behind.
shm() { { ls /dev/shm /tmp/iceoryx2/services /tmp/iceoryx2/nodes 2>/dev/null || true; } | sort; }
before=$(shm)
"$coupler" run "${gate[@]}" --out "$tmp/killed" --end-time 1 --set "$launcher" >"$tmp/killed.log" 2>&1 &
pid=$!
for _ in $(seq 600); do
  grep -q 'window [0-9]*/' "$tmp/killed.log" && break
  sleep 0.1
done
grep -q 'window [0-9]*/' "$tmp/killed.log" || {
  cat "$tmp/killed.log"
  echo "FAILED: the coupled run did not start within 60 s"
  exit 1
}
victim=
for p in $(pgrep -f "fluid-solver participant" || true); do
  if tr '\0' '\n' <"/proc/$p/environ" 2>/dev/null | grep -qx 'OMPI_COMM_WORLD_RANK=1'; then
    victim=$p
  fi
done
[ -n "$victim" ] || { cat "$tmp/killed.log"; echo "FAILED: no rank 1 to kill"; exit 1; }
kill -9 "$victim"
rc=0
wait "$pid" || rc=$?
[ "$rc" != 0 ] || { cat "$tmp/killed.log"; echo "FAILED: the run went on without rank 1"; exit 1; }
grep -q 'coupler: failed: the fluid ended' "$tmp/killed.log" || {
  cat "$tmp/killed.log"
  echo "FAILED: the coupler did not say that the fluid ended"
  exit 1
}
sleep 1
if pgrep -f "fluid-solver participant" >/dev/null; then
  echo "FAILED: fluid processes left running"
  exit 1
fi
after=$(shm)
[ "$before" = "$after" ] || {
  diff <(echo "$before") <(echo "$after") || true
  echo "FAILED: shared memory left behind"
  exit 1
}
echo "mpi_check: the coupled gate with the fluid on 2 MPI ranks wrote the bytes of one rank; a killed rank ended the run cleanly (coupler exit code $rc)"
