#!/usr/bin/env bash
# Regenerates the figures and numbers quoted in docs/model.md.
# Usage: bash scripts/model-figures.sh [RUNS]   (default 1000 runs per case)
set -euo pipefail
cd "$(dirname "$0")/.."
runs=${1:-1000}
cargo build --release -q
bin=target/release/auvnav
out=auvnav-out/model-figures
mkdir -p "$out" docs/figures
for params in printed nominal; do
  for noise in matched mismatched; do
    case_dir="$out/$params-$noise"
    "$bin" paper --params "$params" --noise "$noise" --runs "$runs" --out "$case_dir" --force > "$case_dir.txt"
    cp "$case_dir/position_error.svg" "docs/figures/paper-$params-$noise.svg"
  done
done
for params in printed nominal; do
  "$bin" paper --params "$params" --discretisation van-loan --runs "$runs" --out "$out/$params-vanloan" --force > "$out/$params-vanloan.txt"
  "$bin" paper --params "$params" --precision f32 --runs "$runs" --out "$out/$params-f32" --force > "$out/$params-f32.txt"
done
# One line per case: σ_H and RMS_H at 15 000 s, NEES, single-run spread, diagnostics.
python3 - "$out" <<'PY'
import json, sys, os, glob
out = sys.argv[1]
print(f"{'case':28s} {'σ_H(15000) m':>13s} {'RMS_H m':>9s} {'NEES':>6s} {'p10/p50/p90 single run m':>27s} {'minCorrEig':>11s} {'chol':>4s}")
for d in sorted(glob.glob(os.path.join(out, '*/summary.json'))):
    s = json.load(open(d))
    f = s['final_single_run_error_m']
    name = os.path.basename(os.path.dirname(d))
    print(f"{name:28s} {s['sigma_horizontal_m'][-1]:13.1f} {s['rms_horizontal_m'][-1]:9.1f} {s['nees_horizontal_mean']:6.2f} {f['p10']:8.0f}/{f['p50']:.0f}/{f['p90']:.0f}{'':>8s} {s['min_corr_eigenvalue']:11.2e} {s['cholesky_failures']:4d}")
PY
