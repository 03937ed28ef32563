#!/bin/sh
# The calibration sweep of the `paper` scenario's D11 drifting torque (README, "Calibration of
# the paper scenario"): the hover protocol only (the circle is held out), 30 seeds, for a range
# of drift magnitudes and correlation times, each a copy of assets/scenarios/paper.toml with its
# [torque_drift] section replaced. Prints one row per point: benchmark+EKF's mean RMS (cm),
# MRAC+EKF's mean nu (deg), the flights that did not complete.
#
#   tools/calibration-sweep.sh [BEELINE] [OUT]     (defaults: target/release/beeline, sweep/)
set -eu
beeline=${1:-target/release/beeline}
out=${2:-sweep}
mkdir -p "$out"
# std roll/pitch (uN·m), std yaw (uN·m), correlation time (s)
points="0:0:10 0.1:0.01:10 0.2:0.02:10 0.3:0.03:10 0.4:0.04:10 0.5:0.05:10 0.3:0.03:5 0.3:0.03:20"
printf '| drift roll/pitch, yaw (µN·m) | τ_c (s) | benchmark+EKF RMS n1 / n2 / n3 (cm) | MRAC+EKF ν roll / pitch / yaw (°) | flights not completed |\n|---|---|---|---|---|\n'
for p in $points; do
    rp=${p%%:*}; rest=${p#*:}; yaw=${rest%%:*}; tau=${rest#*:}
    name="drift-$rp-$yaw-$tau"
    sed '/^\[torque_drift\]/,$d' assets/scenarios/paper.toml > "$out/$name.toml"
    enabled=true
    [ "$rp" = 0 ] && enabled=false
    cat >> "$out/$name.toml" <<TOML
[torque_drift]
enabled = $enabled
std_nm = [${rp}e-6, ${rp}e-6, ${yaw}e-6]
correlation_time_s = $tau
TOML
    rm -rf "$out/$name"
    "$beeline" experiment paper --scenario "$out/$name.toml" --protocol hover --runs 30 \
        --out "$out/$name" > /dev/null 2> "$out/$name.err" || true
    python3 - "$out/$name/results.json" "$rp, $yaw" "$tau" <<'PY'
import json, sys
r = json.load(open(sys.argv[1]))["protocols"]["hover"]
b, m = r["benchmark+ekf"], r["mrac+ekf"]
failed = sum(len(c.get("failures", [])) for c in r.values())
flown = sum(len(c["runs"]) + len(c.get("failures", [])) for c in r.values())
f = lambda v: " / ".join(f"{x:.2f}" for x in v)
print(f"| {sys.argv[2]} | {sys.argv[3]} | {f(b['rms_cm']['mean'])} | {f(m['nu_deg'])} | {failed} of {flown} |")
PY
done
