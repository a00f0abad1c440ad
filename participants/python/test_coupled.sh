#!/usr/bin/env bash
# Coupled tests of the Python participant kit against the real fluid-solver, run from the repository
# root with the venv's Python in SPILLWAY_PYTHON:
#
#   SPILLWAY_PYTHON=/tmp/pyvenv/bin/python participants/python/test_coupled.sh
#
# (a) the plate held still: fake-solid (motion = "fixed") and the Python gate (motion = "fixed") on the
#     same case; the fluid's probes (OUT/fluid/probes.csv) must agree to 1e-6 relative (they should be
#     byte-identical);
# (b) the gate on a spring (spawned through the case's coupling.solid_executable): the run completes, the
#     gate turns the way the water pushes it;
# (c) a restart: the spring case to half its time with checkpoints, then --restart latest to the end,
#     gives (b)'s OUT/probes.csv;
# (d) `check` refuses a bad case with its errors, and accepts the cases;
# (e) the Python hydrostatic fluid (a water column at rest) on the clamped plate: the load it sends is
#     rho g h times the wetted span; fem-solid's mid-span deflection within 1% of the Timoshenko beam
#     (bending and shear; the formula and its source in cases/plate_under_water_2d.toml), the same in
#     parallel-explicit, and a restart of the pair byte-identical; solid-solver's deflection reported
#     (checked only to lie within 30% of the formula: the SPH solid at H/8 is about +17%); a NaN from
#     the solid named as the solid's; `check` refusing bad keys; `follow = true` (the depth at the
#     current positions) softening the plate as a one-term Rayleigh-Ritz estimate says (within 10%);
# (f) the minimal fluid of docs/interface.md ("A minimal fluid, every call"), extracted from the
#     document, against fake-solid in both explicit schemes: completes, the solid reads zero forces;
# (0), first: the module's self-test of the wire format.
# Uses the binaries in target/release as they are (COUPLER_BIN to use others). Prints `N passed, M
# failed` last and exits non-zero on any failure.
set -u

root="$(pwd)"
kit="$root/participants/python"
cases="$kit/cases"
bin="${COUPLER_BIN:-$root/target/release}"
py="${SPILLWAY_PYTHON:-python3}"
export SPILLWAY_PYTHON="$py"
passed=0
failed=0
start=$(date +%s.%N)

pass() { passed=$((passed + 1)); echo "PASS $1"; }
fail() { failed=$((failed + 1)); echo "FAIL $1"; [ -n "${2:-}" ] && echo "$2" | sed 's/^/    /'; }

finish() {
    local secs
    secs=$(awk -v a="$start" -v b="$(date +%s.%N)" 'BEGIN { printf "%.1f", b - a }')
    echo "($secs s)"
    echo "$passed passed, $failed failed"
    [ "$failed" -eq 0 ]
    exit
}

if [ ! -f "$kit/spillway_participant.py" ] || [ ! -x "$bin/coupler" ]; then
    fail "setup: run from the repository root with $bin/coupler built"
    finish
fi
if ! "$py" -c 'import iceoryx2' 2>/dev/null; then
    fail "setup: $py cannot import iceoryx2 (set SPILLWAY_PYTHON to the venv's python)"
    finish
fi
for exe in fluid-solver fake-solid fem-solid solid-solver; do
    if [ ! -x "$bin/$exe" ]; then
        fail "setup: $bin/$exe is missing"
        finish
    fi
done

tmp="$(mktemp -d "${TMPDIR:-/tmp}/spillway-py-test.XXXXXX")"
trap 'rm -rf "$tmp"' EXIT

# run NAME OUT ARGS...: coupler run, log in $tmp/NAME.log; returns the coupler's exit code
run() {
    local name="$1"
    shift
    timeout 120 "$bin/coupler" run "$@" >"$tmp/$name.log" 2>&1
}

# json FILE EXPR: prints EXPR evaluated with d = the JSON of FILE
json() {
    "$py" -c 'import json, sys; d = json.load(open(sys.argv[1])); print(eval(sys.argv[2]))' "$1" "$2"
}

# leftover RUN_ID: the iceoryx2 services of the run still there (none expected)
leftover() {
    "$py" - "$1" <<'EOF'
import sys, iceoryx2 as iox2
iox2.set_log_level(iox2.LogLevel.Error)
names = []
for s in iox2.Service.list(iox2.config.global_config(), iox2.ServiceType.Ipc):
    n = s.name().to_string()
    if f"spillway/{sys.argv[1]}/" in n:
        names.append(n)
print(" ".join(names))
EOF
}

check_completed() { # LABEL OUT LOG
    local status
    status=$(json "$2/summary.json" 'd["status"]' 2>/dev/null)
    if [ "$status" = "completed" ]; then
        pass "$1: the coupler's summary.json status is completed"
    else
        fail "$1: status ${status:-<no summary.json>}" "$(grep -v '%  window' "$3" | tail -n 8)"
    fi
    local left
    left=$(leftover "$(json "$2/summary.json" 'd["run_id"]' 2>/dev/null)" 2>&1)
    if [ -z "$left" ]; then
        pass "$1: no iceoryx2 service of the run left behind"
    else
        fail "$1: services left behind" "$left"
    fi
}

# --- (0) the wire format (ids hash test vectors, message sizes, round trips) -----------------------

if out=$("$py" -B "$kit/spillway_participant.py" 2>&1); then
    pass "(0) $out"
else
    fail "(0) the module's self-test" "$out"
fi

# --- (a) fake-solid and the Python gate, both fixed: the fluid sees the same plate -------------------

plate="$cases/plate_fixed_2d.toml"
run fake_fixed "$plate" --solid-exe "$bin/fake-solid" --out "$tmp/fake_fixed"
rc_fake=$?
run gate_fixed "$plate" --solid-exe "$kit/rigid-gate" --out "$tmp/gate_fixed"
rc_gate=$?
if [ $rc_fake -eq 0 ] && [ $rc_gate -eq 0 ]; then
    pass "(a) both fixed-plate runs exit 0"
else
    fail "(a) fixed-plate runs: fake-solid exit $rc_fake, rigid-gate exit $rc_gate" \
        "$(grep -v '%  window' "$tmp/gate_fixed.log" | tail -n 8)"
fi
check_completed "(a) python gate" "$tmp/gate_fixed" "$tmp/gate_fixed.log"
cmp_out=$("$py" - "$tmp/fake_fixed/fluid/probes.csv" "$tmp/gate_fixed/fluid/probes.csv" <<'EOF'
import sys
a, b = (open(p).read().splitlines() for p in sys.argv[1:3])
if len(a) < 3 or a[0] != b[0] or len(a) != len(b):
    print(f"different shapes: {len(a)} and {len(b)} lines, headers {a[:1]} / {b[:1]}")
    sys.exit(1)
worst = 0.0
for ra, rb in zip(a[1:], b[1:]):
    for x, y in zip(map(float, ra.split(",")), map(float, rb.split(","))):
        rel = abs(x - y) / max(abs(x), abs(y), 1e-30)
        worst = max(worst, rel)
same = "byte-identical" if a == b else "not byte-identical"
print(f"{len(a) - 1} rows x {len(a[0].split(','))} columns, max relative difference {worst:.3g}, {same}")
sys.exit(0 if worst <= 1e-6 else 1)
EOF
)
if [ $? -eq 0 ]; then
    pass "(a) fluid probes agree: $cmp_out"
else
    fail "(a) fluid probes differ" "$cmp_out"
fi
# the solid's side: the total fluid force each one read is the same too
forces=$("$py" - "$tmp/fake_fixed/solid/probes.csv" "$tmp/gate_fixed/solid/probes.csv" <<'EOF'
import csv, sys
fa = list(csv.DictReader(open(sys.argv[1])))
fb = list(csv.DictReader(open(sys.argv[2])))
ok = len(fa) == len(fb) > 0 and all(
    ra["t"] == rb["t"] and ra["force_x"] == rb["gate_force_x"] and ra["force_y"] == rb["gate_force_y"]
    for ra, rb in zip(fa, fb))
print(f"{len(fa)} / {len(fb)} rows")
sys.exit(0 if ok else 1)
EOF
)
if [ $? -eq 0 ]; then
    pass "(a) the fluid forces the two solids read are identical ($forces)"
else
    fail "(a) the fluid forces the two solids read differ" "$forces"
fi

# --- (b) the spring gate ---------------------------------------------------------------------------

spring="$cases/gate_spring_2d.toml"
run spring "$spring" --out "$tmp/spring"   # the solid from coupling.solid_executable
rc=$?
if [ $rc -eq 0 ]; then
    pass "(b) spring gate run exits 0"
else
    fail "(b) spring gate run exits $rc" "$(grep -v '%  window' "$tmp/spring.log" | tail -n 8)"
fi
check_completed "(b) spring gate" "$tmp/spring" "$tmp/spring.log"
turn=$("$py" - "$tmp/spring/solid/probes.csv" "$tmp/spring/solid/summary.json" <<'EOF'
import csv, json, math, sys
rows = list(csv.DictReader(open(sys.argv[1])))
s = json.load(open(sys.argv[2]))
angle = float(rows[-1]["gate_angle"])
moments = [float(r["gate_moment"]) for r in rows]
fx = [float(r["gate_force_x"]) for r in rows]
mean_m = sum(moments) / len(moments)
mean_fx = sum(fx) / len(fx)
# the lower edge's horizontal displacement: 0.15 m below the hinge
tip_dx = 0.15 * math.sin(angle)
print(f"t = {rows[-1]['t']}: angle {angle:.4g} rad (lower edge dx {1e3 * tip_dx:.2f} mm), mean fluid "
      f"moment {mean_m:.4g} N m/m, mean fluid force x {mean_fx:.4g} N/m, solid status {s['status']}")
# the water (on the -x side) pushes +x; about a hinge above, that turns the gate counter-clockwise
ok = (s["status"] == "completed" and mean_fx > 0 and mean_m > 0 and angle > 0 and tip_dx > 1e-3
      and len(rows) == 26)
sys.exit(0 if ok else 1)
EOF
)
if [ $? -eq 0 ]; then
    pass "(b) the gate turns the way the water pushes: $turn"
else
    fail "(b) the gate's motion" "$turn"
fi

# --- (c) restart: half with checkpoints, then --restart latest ----------------------------------------

run half "$spring" --out "$tmp/restart" --end-time 0.024 --checkpoint-every 0.01
rc1=$?
run rest "$spring" --out "$tmp/restart" --restart latest
rc2=$?
if [ $rc1 -eq 0 ] && [ $rc2 -eq 0 ] && [ -f "$tmp/restart/solid/checkpoints/solid_w0000000200.ckpt" ]; then
    from=$(json "$tmp/restart/summary.json" 'd["restarted_from"]["window"]' 2>/dev/null)
    if cmp -s "$tmp/spring/probes.csv" "$tmp/restart/probes.csv" && [ "$from" = "200" ]; then
        pass "(c) restarted from window $from: OUT/probes.csv byte-identical to the uninterrupted run"
    else
        fail "(c) the restarted run (from ${from:-?}) differs from the uninterrupted one" \
            "$(diff "$tmp/spring/probes.csv" "$tmp/restart/probes.csv" | head -n 6)"
    fi
else
    fail "(c) restart runs: exit $rc1 then $rc2" "$(grep -v '%  window' "$tmp/rest.log" | tail -n 8)"
fi

# --- (d) check -------------------------------------------------------------------------------------

if out=$("$kit/rigid-gate" check "$spring" --participant 2>&1); then
    pass "(d) check accepts the spring case: $out"
else
    fail "(d) check refuses the spring case" "$out"
fi
out=$("$kit/rigid-gate" check "$spring" --participant --set solid.python_gate.stiffness=-1 \
    --set solid.python_gate.hinges=1 2>&1)
rc=$?
if [ $rc -ne 0 ] && echo "$out" | grep -q 'solid.python_gate.stiffness' \
    && echo "$out" | grep -q 'solid.python_gate.hinges'; then
    pass "(d) check refuses a bad override with every error (exit $rc)"
else
    fail "(d) check of a bad case: exit $rc" "$out"
fi
if out=$("$bin/coupler" check "$plate" --solid-exe "$kit/rigid-gate" 2>&1); then
    pass "(d) coupler check accepts the fixed case with the Python gate"
else
    fail "(d) coupler check refuses the fixed case" "$out"
fi

# --- (e) the hydrostatic fluid: the plate under water -----------------------------------------------

water="$cases/plate_under_water_2d.toml"
# deflection OUT TOLERANCE: the last mid_dy against the Timoshenko beam (asserted within TOLERANCE,
# relative), the fluid's load against rho_w g h L (1e-5), the plate at rest (the last probe interval
# moved it by less than 1e-3 of it)
deflection() {
    "$py" - "$water" "$1/solid/probes.csv" "$1/fluid/probes.csv" "$2" <<'EOF'
import csv, math, sys, tomllib
case = tomllib.load(open(sys.argv[1], "rb"))
solid, h = case["solid"], case["fluid"]["hydrostatic"]
g = -case["gravity"][1]
E, nu, rho_s = solid["youngs_modulus"], solid["poisson_ratio"], solid["density"]
b = solid["blocks"][0]
H = b["max"][1] - b["min"][1]
L = solid["clamps"][1]["min"][0] - solid["clamps"][0]["max"][0]
depth = h["surface"] - b["max"][1]
p = h["density"] * g * depth                   # the water's pressure on the top face, Pa
q = p + rho_s * g * H                          # plus the plate's own weight (the solid applies it)
Ep, G, I, A, kappa = E / (1 - nu * nu), E / (2 * (1 + nu)), H ** 3 / 12, H, 5.0 / 6.0
# Timoshenko beam clamped at both ends, uniform load, mid-span (Timoshenko & Gere, Mechanics of
# Materials): bending q L^4 / (384 E' I) plus shear q L^2 / (8 kappa G A), plane strain
w_b = q * L ** 4 / (384 * Ep * I)
w_s = q * L ** 2 / (8 * kappa * G * A)
w = -(w_b + w_s)
rows = list(csv.DictReader(open(sys.argv[2])))
got, before = float(rows[-1]["mid_dy"]), float(rows[-2]["mid_dy"])
err = got / w - 1
load = float(list(csv.DictReader(open(sys.argv[3])))[-1]["load_y"])
load_err = load / (-p * L) - 1
settled = abs(got - before) / abs(got)
tol = float(sys.argv[4])
print(f"mid-span {got:.5e} m, Timoshenko {w:.5e} m (bending {-w_b:.5e}, shear {-w_s:.5e}): "
      f"{100 * err:+.2f}%; load {load:.5g} N/m, rho g h L {-p * L:.5g} ({load_err:+.1e}); "
      f"the last probe interval moved it {settled:.1e}")
sys.exit(0 if abs(err) <= tol and abs(load_err) <= 1e-5 and settled <= 1e-3 else 1)
EOF
}

run water_fem "$water" --solid-exe "$bin/fem-solid" --out "$tmp/water_fem"
rc=$?
check_completed "(e) hydrostatic fluid + fem-solid" "$tmp/water_fem" "$tmp/water_fem.log"
if [ $rc -eq 0 ] && out=$(deflection "$tmp/water_fem" 0.01); then
    pass "(e) fem-solid within 1% of the Timoshenko beam: $out"
else
    fail "(e) fem-solid under the water column (exit $rc)" \
        "${out:-$(grep -v '%  window' "$tmp/water_fem.log" | tail -n 8)}"
fi
# follow = true: the depth at the current positions, so the sagging plate carries more water. One-term
# Rayleigh-Ritz with the clamped beam's static shape phi = 16 s^2 (1 - s)^2 (s = x / L): the extra load
# rho_w g w(x) softens it by x / (1 - x), x = rho_w g (int phi^2 / int phi) w_dead / q, int phi^2 /
# int phi = (256/630) / (16/30) = 0.762: about +0.70% here; asserted within a tenth of that
run water_follow "$water" --solid-exe "$bin/fem-solid" --out "$tmp/water_follow" \
    --set fluid.hydrostatic.follow=true
rc=$?
out=$("$py" - "$water" "$tmp/water_fem/solid/probes.csv" "$tmp/water_follow/solid/probes.csv" <<'EOF'
import csv, sys, tomllib
case = tomllib.load(open(sys.argv[1], "rb"))
solid, h = case["solid"], case["fluid"]["hydrostatic"]
g = -case["gravity"][1]
H = solid["blocks"][0]["max"][1] - solid["blocks"][0]["min"][1]
q = h["density"] * g * (h["surface"] - solid["blocks"][0]["max"][1]) + solid["density"] * g * H
dead, follow = (abs(float(list(csv.DictReader(open(p)))[-1]["mid_dy"])) for p in sys.argv[2:4])
x = h["density"] * g * (256 / 630) / (16 / 30) * dead / q
want, got = x / (1 - x), follow / dead - 1
print(f"the following load deflects it {100 * got:+.3f}% more, Rayleigh-Ritz {100 * want:+.3f}%")
sys.exit(0 if abs(got - want) <= 0.1 * want else 1)
EOF
)
orc=$?
if [ $rc -eq 0 ] && [ $orc -eq 0 ]; then
    pass "(e) follow = true: $out"
else
    fail "(e) follow = true (exit $rc)" "${out:-$(grep -v '%  window' "$tmp/water_follow.log" | tail -n 4)}"
fi
run water_par "$water" --solid-exe "$bin/fem-solid" --out "$tmp/water_par" \
    --set 'coupling.scheme="parallel-explicit"'
rc=$?
if [ $rc -eq 0 ] && cmp -s "$tmp/water_fem/probes.csv" "$tmp/water_par/probes.csv"; then
    pass "(e) parallel-explicit gives the same probes byte for byte (a dead load: no lag to differ by)"
else
    fail "(e) parallel-explicit (exit $rc) differs from serial" \
        "$(diff "$tmp/water_fem/probes.csv" "$tmp/water_par/probes.csv" 2>&1 | head -n 6)"
fi
run water_half "$water" --solid-exe "$bin/fem-solid" --out "$tmp/water_restart" --end-time 0.02 \
    --checkpoint-every 0.01
rc1=$?
run water_rest "$water" --solid-exe "$bin/fem-solid" --out "$tmp/water_restart" --restart latest
rc2=$?
if [ $rc1 -eq 0 ] && [ $rc2 -eq 0 ] && [ -f "$tmp/water_restart/fluid/checkpoints/fluid_w0000000100.ckpt" ] \
    && cmp -s "$tmp/water_fem/probes.csv" "$tmp/water_restart/probes.csv"; then
    pass "(e) the fluid and fem-solid restarted from window 100: OUT/probes.csv byte-identical"
else
    fail "(e) restart: exit $rc1 then $rc2" \
        "$(grep -v '%  window' "$tmp/water_rest.log" | tail -n 4; \
           diff "$tmp/water_fem/probes.csv" "$tmp/water_restart/probes.csv" 2>&1 | head -n 4)"
fi
# the SPH solid (about 20 s of the 2 cores' time: 21,400 steps of 1,536 particles)
run water_sph "$water" --solid-exe "$bin/solid-solver" --out "$tmp/water_sph"
rc=$?
check_completed "(e) hydrostatic fluid + solid-solver" "$tmp/water_sph" "$tmp/water_sph.log"
if [ $rc -eq 0 ] && out=$(deflection "$tmp/water_sph" 0.3); then
    pass "(e) solid-solver (reported; the SPH solid at H/8 is too soft in bending): $out"
else
    fail "(e) solid-solver under the water column (exit $rc)" \
        "${out:-$(grep -v '%  window' "$tmp/water_sph.log" | tail -n 8)}"
fi
# a NaN from the solid (fake-solid's state tagged 11, written after window 10): the Python fluid fails
# in window 11 with the contract's wording, and the coupler names the solid as the producer
run water_nan "$water" --solid-exe "$bin/fake-solid" --out "$tmp/water_nan" \
    --set 'coupling.solid_args=["--fault", "nan-at=10"]'
rc=$?
status=$(json "$tmp/water_nan/summary.json" 'd["status"]' 2>/dev/null)
want="failed: the solid sent a non-finite value (noticed by the fluid): the fluid failed in window 11"
if [ $rc -eq 1 ] && [ "${status#"$want"}" != "$status" ]; then
    pass "(e) a NaN from the solid is named as the solid's (exit $rc): $status"
else
    fail "(e) a NaN from the solid: exit $rc, status ${status:-?}" \
        "$(grep -v '%  window' "$tmp/water_nan.log" | tail -n 4)"
fi
out=$("$kit/hydrostatic-fluid" check "$water" --participant --set 'fluid.hydrostatic.normal=[0, 0]' \
    --set fluid.hydrostatic.depth=1 --set fluid.dx=-1 2>&1)
rc=$?
if [ $rc -ne 0 ] && echo "$out" | grep -q 'fluid.hydrostatic.normal' \
    && echo "$out" | grep -q 'fluid.hydrostatic.depth' && echo "$out" | grep -q 'fluid.dx'; then
    pass "(e) hydrostatic-fluid check refuses bad keys with every error (exit $rc)"
else
    fail "(e) hydrostatic-fluid check of a bad case: exit $rc" "$out"
fi

# --- (f) the minimal fluid of docs/interface.md, as written there, against fake-solid ------------------

doc="$root/docs/interface.md"
awk '/<!-- fluid-skeleton -->/ { on = 1; next } on && /^```python/ { code = 1; next }
     code && /^```/ { exit } code { print }' "$doc" >"$tmp/skeleton.py"
printf '#!/bin/sh\nexec "%s" "%s" "$@"\n' "$py" "$tmp/skeleton.py" >"$tmp/skeleton-fluid"
chmod +x "$tmp/skeleton-fluid"
for scheme in serial-explicit parallel-explicit; do
    run "skel_$scheme" "$plate" --fluid-exe "$tmp/skeleton-fluid" --solid-exe "$bin/fake-solid" \
        --out "$tmp/skel_$scheme" --set "coupling.scheme=\"$scheme\""
    rc=$?
    check_completed "(f) the skeleton fluid, $scheme" "$tmp/skel_$scheme" "$tmp/skel_$scheme.log"
    # it sends zero forces: fake-solid's total of what it read is exactly 0 in every row, 100 windows
    zero=$("$py" - "$tmp/skel_$scheme/solid/probes.csv" "$tmp/skel_$scheme/summary.json" <<'EOF'
import csv, json, sys
rows = list(csv.DictReader(open(sys.argv[1])))
done = json.load(open(sys.argv[2]))["windows_done"]
print(f"{len(rows)} rows, windows_done {done}")
sys.exit(0 if len(rows) == 11 and done == 100
         and all(float(r["force_x"]) == 0 == float(r["force_y"]) for r in rows) else 1)
EOF
)
    zrc=$?
    if [ $rc -eq 0 ] && [ $zrc -eq 0 ] && [ -s "$tmp/skeleton.py" ]; then
        pass "(f) the skeleton fluid of docs/interface.md runs $scheme: $zero, zero forces read"
    else
        fail "(f) the skeleton fluid, $scheme (exit $rc)" \
            "$zero $(grep -v '%  window' "$tmp/skel_$scheme.log" | tail -n 6)"
    fi
done

finish
