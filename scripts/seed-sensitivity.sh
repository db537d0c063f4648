#!/usr/bin/env bash
# Sensitivity of the seed's case quoted in docs/model.md: heading (0°, 45°, 90°) and which noise
# source dominates (gyros only / everything but the gyros), for the `printed` set (and heading
# for `nominal`). Usage: bash scripts/seed-sensitivity.sh [RUNS] (default 100).
set -euo pipefail
cd "$(dirname "$0")/.."
runs=${1:-100}
cargo build --release -q
bin=target/release/auvnav
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
# One built-in set as a stand-alone parameter file (the top-level form `--params FILE` reads).
extract() {
  sed -n "/^\[$1\]/,/^\[nominal\]/p" params/seed.toml | sed "/^\[nominal\]/d; s/^\[$1\.\(.*\)\]/[\1]/; s/^\[$1\]//"
}
report() { # label file
  "$bin" paper --params "$2" --runs "$runs" --out "$tmp/out" --force > /dev/null
  python3 -c "import json,sys; s=json.load(open('$tmp/out/summary.json')); print(f\"{sys.argv[1]:40s} σ_H(15000) {s['sigma_horizontal_m'][-1]:8.1f} m  RMS_H {s['rms_horizontal_m'][-1]:8.1f} m\")" "$1"
}
for set in printed nominal; do
  for hd in 0 45 90; do
    extract "$set" | sed "s/heading = \"0 deg\"/heading = \"$hd deg\"/" > "$tmp/$set-$hd.toml"
    report "$set, heading $hd°" "$tmp/$set-$hd.toml"
  done
done
extract printed | sed 's/offset_sigma = "0.05 m\/s"/offset_sigma = "0 m\/s"/; s/drift_angle_sigma = "1.745e-3 rad"/drift_angle_sigma = "0 rad"/; s/scale_factor_sigma = "0.001"/scale_factor_sigma = "0"/' > "$tmp/gyro-only.toml"
report "printed, gyro drifts only (no DVL errors)" "$tmp/gyro-only.toml"
extract printed | sed 's/drift_sigma = "4.85e-6 rad\/s"/drift_sigma = "0 rad\/s"/' > "$tmp/no-gyro.toml"
report "printed, everything but the gyro drifts" "$tmp/no-gyro.toml"
