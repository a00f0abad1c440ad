#!/usr/bin/env bash
# The GPU figures of issue 13, in one run on a machine with a GPU (e.g. the `device` machine of a
# development session): build, the GPU twin tests against the CPU, the standalone 3D dam-break bench at
# about 1M and 5M fluid particles, and the 3D coupled rubber gate at the paper's resolution for a short
# simulated time with the GPU fluid, and the coupling's share of the GPU coupled step (`fluid-solver
# bench --coupled`). Results go to $OUT (default ./gpu-check); everything is logged.
#
#   bash scripts/gpu_device_check.sh            # about 8 minutes on an H100 after the build
#   GATE_END=0.01 bash scripts/gpu_device_check.sh
set -uo pipefail
cd "$(dirname "$0")/.."
OUT=${OUT:-gpu-check}
GATE_END=${GATE_END:-0.005}
mkdir -p "$OUT"
log() { echo "== $*" | tee -a "$OUT/steps.log"; }
{ nvidia-smi || true; lscpu | head -20; } > "$OUT/machine.txt" 2>&1

log "build"
cargo build --release --bins > "$OUT/build.log" 2>&1 || { echo "build failed"; tail -50 "$OUT/build.log"; exit 1; }

log "GPU twin tests (stage twins, coupled twins, restarts)"
SPILLWAY_REQUIRE_GPU=1 timeout 600 cargo test --release -p fluid-solver --lib gpu:: \
  > "$OUT/gpu_unit_tests.log" 2>&1; echo "unit rc $?" | tee -a "$OUT/steps.log"
SPILLWAY_REQUIRE_GPU=1 timeout 600 cargo test --release -p spillway-tests --test e2e coupled_gpu:: -- --nocapture \
  > "$OUT/coupled_gpu_tests.log" 2>&1; echo "coupled rc $?" | tee -a "$OUT/steps.log"

log "standalone 3D dam break, GPU, ~1M and ~5M fluid particles"
timeout 600 target/release/fluid-solver bench --backend gpu --sizes-2d --sizes-3d 1000000,5000000 \
  --steps 100 --warmup 10 --json "$OUT/bench_3d_gpu.json" > "$OUT/bench_3d_gpu.log" 2>&1
echo "bench rc $?" | tee -a "$OUT/steps.log"

# the box the gate can swing through (its cell list and the walls whose sums follow it)
REGION='fluid.structure_region={min=[0.05,-0.005,-0.005],max=[0.2,0.055,0.11]}'
log "coupling's share of the GPU coupled step, 3D gate at the paper's resolution (fluid side)"
timeout 600 target/release/fluid-solver bench --coupled cases/rubber_gate_3d.toml --backend gpu \
  --steps 50 --warmup 5 --json "$OUT/bench_coupled_3d.json" > "$OUT/bench_coupled_3d.log" 2>&1
timeout 600 target/release/fluid-solver bench --coupled cases/rubber_gate_3d.toml --backend gpu \
  --set "$REGION" --steps 50 --warmup 5 --json "$OUT/bench_coupled_3d_region.json" \
  > "$OUT/bench_coupled_3d_region.log" 2>&1
echo "coupled bench rc $?" | tee -a "$OUT/steps.log"

log "3D coupled gate, paper resolution, GPU fluid, to $GATE_END s"
timeout 900 target/release/coupler run cases/rubber_gate_3d.toml --out "$OUT/gate3d" \
  --set fluid.backend=gpu --set "$REGION" --end-time "$GATE_END" > "$OUT/gate3d.log" 2>&1
echo "gate rc $?" | tee -a "$OUT/steps.log"
# keep the summaries and probes, not the particle files
find "$OUT/gate3d" -name '*.vtu' -delete 2>/dev/null || true
python3 - "$OUT" <<'PY' || true
import json, sys, os
out = sys.argv[1]
p = os.path.join(out, "gate3d", "summary.json")
if os.path.exists(p):
    s = json.load(open(p))
    f = s.get("fluid") or {}
    c = f.get("coupling") or {}
    comp, wait, exch = c.get("compute_s"), c.get("wait_s"), c.get("exchange_s")
    print("fluid backend:", s.get("fluid_backend"))
    print("windows:", s.get("windows_done"), "wall:", s.get("wall_time_s"), "s")
    if comp:
        tot = comp + (wait or 0) + (exch or 0)
        print(f"fluid compute {comp:.2f} s, wait {wait:.2f} s, exchange {exch:.4f} s of {tot:.2f} s")
PY
log "done"
