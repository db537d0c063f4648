"""The 13-state filter step side by side: FilterPy's ``KalmanFilter`` against ``auvnav bench``.

The work is the seed's filter epoch (Qian & Ding 2010): a 13-state predict with a diagonal
process noise and a 2-row DVL update (H is 2×13, R 2×2). FilterPy does it with dense numpy
products (its cost does not depend on how many entries of Φ or H are zero), auvnav with the
structured kernels of ``src/math/structured.rs`` (``auvnav bench``'s row
"filter predict + update"). FilterPy's Φ here is the identity plus a small dense coupling,
H has the seed's six non-zeros; neither changes FilterPy's cost, and the matrices are kept
well conditioned so that the loop measures arithmetic, not overflow.

Each figure is the median of ``--repeat`` (≥ 5) measurements, FilterPy and auvnav interleaved
(one FilterPy timing, then one ``auvnav bench`` run, ...), so that a busy machine slows both.

Install (a benchmark, not a test; CI does not install FilterPy)::

    python3 -m venv target/peers && target/peers/bin/pip install numpy filterpy
    cargo build --release --bin auvnav
    target/peers/bin/python python/benchmarks/filter_step.py [--repeat 7] [--steps 20000]
"""

import argparse
import json
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
from filterpy.kalman import KalmanFilter

ROOT = Path(__file__).resolve().parents[2]
ROW = "filter predict + update"


def filterpy_step_us(steps: int, seed: int = 1) -> float:
    """Microseconds per predict + update of a 13-state FilterPy filter, over ``steps`` steps."""
    rng = np.random.default_rng(seed)
    n, m = 13, 2
    kf = KalmanFilter(dim_x=n, dim_z=m)
    kf.F = np.eye(n) + 1e-3 * rng.standard_normal((n, n))
    kf.Q = np.diag(rng.uniform(1e-12, 1e-8, n))
    h = np.zeros((m, n))
    h[0, 2], h[0, 3], h[0, 10], h[1, 2], h[1, 3], h[1, 11] = 1.0, 0.1, 0.5, -0.1, 1.0, 0.5
    kf.H = h
    kf.R = np.diag([0.005**2, 0.005**2])
    kf.P = np.eye(n) * 1e-4
    z = rng.standard_normal((steps, m)) * 0.005
    t0 = time.perf_counter()
    for k in range(steps):
        kf.predict()
        kf.update(z[k])
    return (time.perf_counter() - t0) / steps * 1e6


def auvnav_step_us(binary: Path, seconds: float) -> float:
    """``auvnav bench``'s measured predict + update, in microseconds."""
    out = subprocess.run(
        [str(binary), "bench", "--seconds", str(seconds), "--json"],
        check=True,
        capture_output=True,
        text=True,
    ).stdout
    for row in json.loads(out):
        if row["kernel"] == ROW:
            return float(row["measured"])
    raise SystemExit(f"auvnav bench printed no row {ROW!r}")


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--repeat", type=int, default=7, help="measurements of each (≥ 5)")
    p.add_argument("--steps", type=int, default=20000, help="FilterPy steps per measurement")
    p.add_argument("--seconds", type=float, default=0.3, help="auvnav bench --seconds")
    p.add_argument("--auvnav", type=Path, default=ROOT / "target/release/auvnav")
    a = p.parse_args()
    if a.repeat < 5:
        p.error("--repeat must be at least 5 (a median of fewer says little on a shared machine)")
    fp, av = [], []
    filterpy_step_us(200)  # numpy's first calls allocate; not timed
    for _ in range(a.repeat):
        fp.append(filterpy_step_us(a.steps))
        av.append(auvnav_step_us(a.auvnav, a.seconds))
    f, g = statistics.median(fp), statistics.median(av)
    print(f"13-state predict + update, medians of {a.repeat} interleaved measurements:")
    print(f"  FilterPy {f:8.2f} µs   (all: {', '.join(f'{x:.1f}' for x in fp)})")
    print(f"  auvnav   {g:8.3f} µs   (all: {', '.join(f'{x:.2f}' for x in av)})")
    print(f"  ratio    {f / g:8.1f} ×   (the issue's target: ≥ 70 ×)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
