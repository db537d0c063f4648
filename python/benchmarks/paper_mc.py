"""The seed Monte Carlo of ``auvnav paper`` in vectorised numpy, and the two side by side.

The work is ``auvnav paper``'s (src/analysis/linear_mc.rs) on the model it uses, read from
``auvnav paper --dump-model FILE.json`` (Φ_k, Q_k, H_k of every epoch, P₀ and R of the filter
and of the truth): a covariance run of the conventional filter (P⁻ = Φ P Φᵀ + Q,
K = P⁻ Hᵀ S⁻¹, P = (I − K H) P⁻) that gives every epoch's gain K_k, then R Monte Carlo runs,
vectorised over the runs (a runs × 13 array), of the estimation error of that filter:

    E₀ ~ N(0, P₀ᵗ),   E⁻ = Φ E + W,   ν = H E⁻ + V,   E = E⁻ − K ν,

W ~ N(0, Qᵗ) drawn for the states Qᵗ drives (7 of the 13 in the seed's set-up), V ~ N(0, Rᵗ),
reduced per epoch to the statistics ``paper`` writes: RMS of the north and east position
error, mean NEES of the horizontal position and mean NIS. This is the recursion auvnav's f64
shared-gain kernel runs (one product with Φ per epoch), so both sides do the same work; the
random numbers are numpy's (PCG64, its ziggurat normals), so the two agree within Monte Carlo
error, not bit for bit (python/tests/test_paper_mc.py checks it).

The timing is side by side (``--repeat`` ≥ 5, numpy and auvnav interleaved so that a busy
machine slows both; medians): numpy's covariance run + Monte Carlo (the model already in
memory: the file's reading is not timed, which favours numpy), against the whole ``auvnav
paper --runs R`` command (start-up, the model, covariance run, Monte Carlo, every output file).

Install (a benchmark, not a test; CI does not run it)::

    python3 -m venv target/peers && target/peers/bin/pip install numpy
    cargo build --release --bin auvnav
    target/peers/bin/python python/benchmarks/paper_mc.py [--runs 1000 10000] [--repeat 5]
"""

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
CHECKPOINTS = (3000.0, 6000.0, 9000.0, 12000.0, 15000.0)


class Model:
    """``auvnav paper --dump-model`` read into arrays."""

    def __init__(self, path):
        d = json.loads(Path(path).read_text())
        self.step = float(d["step_s"])
        self.epochs = int(d["epochs"])
        self.runs = int(d["runs"])
        self.seed = int(d["seed"])
        self.p0_filter = np.array(d["p0_filter_diag"])
        self.p0_truth = np.array(d["p0_truth_diag"])
        self.r_filter = np.array(d["r_filter"]).reshape(2, 2)
        self.r_truth = np.array(d["r_truth"]).reshape(2, 2)
        k = self.epochs
        self.phi = np.array(d["phi"]).reshape(k, 13, 13)
        self.q_filter = np.array(d["q_filter"]).reshape(k, 13, 13)
        self.q_truth = np.array(d["q_truth"]).reshape(k, 13, 13)
        self.h = np.array(d["h"]).reshape(k, 2, 13)
        self.m_per_lat = np.array(d["m_per_lat"])
        self.m_per_lon = np.array(d["m_per_lon"])
        self.times = self.step * np.arange(1, k + 1)


def covariance_run(m):
    """The conventional filter on the nominal model: per epoch the gain K (13×2), the
    innovation covariance's inverse S⁻¹, the position block's inverse P_pos⁻¹ and the predicted
    1σ north and east error (m)."""
    k_epochs = m.epochs
    p = np.diag(m.p0_filter)
    eye = np.eye(13)
    gains = np.empty((k_epochs, 13, 2))
    s_inv = np.empty((k_epochs, 2, 2))
    p_pos_inv = np.empty((k_epochs, 2, 2))
    sigma = np.empty((k_epochs, 2))
    for k in range(k_epochs):
        phi, h = m.phi[k], m.h[k]
        p = phi @ p @ phi.T + m.q_filter[k]
        pht = p @ h.T
        s = h @ pht + m.r_filter
        si = np.linalg.inv(s)
        gain = pht @ si
        p = (eye - gain @ h) @ p
        gains[k], s_inv[k] = gain, si
        p_pos_inv[k] = np.linalg.inv(p[:2, :2])
        sigma[k] = np.sqrt(p[0, 0]) * m.m_per_lat[k], np.sqrt(p[1, 1]) * m.m_per_lon[k]
    return {"gain": gains, "s_inv": s_inv, "p_pos_inv": p_pos_inv, "sigma": sigma}


def psd_sqrt(q):
    """L with L Lᵀ = q for a symmetric positive semi-definite q (eigen-decomposition)."""
    w, v = np.linalg.eigh(0.5 * (q + q.T))
    return v * np.sqrt(np.maximum(w, 0.0))


def monte_carlo(m, cov, runs, seed):
    """``runs`` runs of the error recursion (module docs), vectorised over runs: per epoch the
    RMS north and east error (m), the mean horizontal NEES and the mean NIS."""
    rng = np.random.default_rng(seed)
    k_epochs = m.epochs
    e = rng.standard_normal((runs, 13)) * np.sqrt(m.p0_truth)
    q_sqrt = np.sqrt(np.maximum(np.einsum("kii->ki", m.q_truth), 0.0))
    diagonal = all(np.count_nonzero(q - np.diag(np.diag(q))) == 0 for q in m.q_truth)
    # The states the diagonal Qᵗ drives (the same at every epoch in the seed's set-up).
    noisy = [np.flatnonzero(q) for q in q_sqrt]
    full_sqrt = [] if diagonal else [psd_sqrt(q) for q in m.q_truth]
    rms = np.empty((k_epochs, 2))
    nees = np.empty(k_epochs)
    nis = np.empty(k_epochs)
    r_sqrt = np.linalg.cholesky(m.r_truth)
    for k in range(k_epochs):
        e = e @ m.phi[k].T
        if diagonal:
            i = noisy[k]
            e[:, i] += rng.standard_normal((runs, i.size)) * q_sqrt[k, i]
        else:
            e += rng.standard_normal((runs, 13)) @ full_sqrt[k].T
        nu = e @ m.h[k].T + rng.standard_normal((runs, 2)) @ r_sqrt.T
        e -= nu @ cov["gain"][k].T
        pos = e[:, :2]
        dn, de = pos[:, 0] * m.m_per_lat[k], pos[:, 1] * m.m_per_lon[k]
        rms[k] = np.sqrt(np.mean(dn * dn)), np.sqrt(np.mean(de * de))
        nees[k] = np.mean(np.einsum("ri,ij,rj->r", pos, cov["p_pos_inv"][k], pos))
        nis[k] = np.mean(np.einsum("ri,ij,rj->r", nu, cov["s_inv"][k], nu))
    return {"rms": rms, "nees": nees, "nis": nis}


def study(m, runs, seed):
    """Covariance run + Monte Carlo: σ_H and RMS_H at the checkpoints, mean NEES_H and NIS."""
    cov = covariance_run(m)
    mc = monte_carlo(m, cov, runs, seed)
    at = [int(np.argmin(np.abs(m.times - t))) for t in CHECKPOINTS]
    return {
        "times_s": [float(m.times[k]) for k in at],
        "sigma_horizontal_m": [float(np.hypot(*cov["sigma"][k])) for k in at],
        "rms_horizontal_m": [float(np.hypot(*mc["rms"][k])) for k in at],
        "nees_horizontal_mean": float(np.mean(mc["nees"])),
        "nis_mean": float(np.mean(mc["nis"])),
    }


def auvnav_paper(binary, runs, out, extra=()):
    """Wall time of the whole ``auvnav paper --runs RUNS`` command, s, and its summary.json."""
    t0 = time.perf_counter()
    subprocess.run(
        [str(binary), "paper", "--runs", str(runs), "--out", str(out), "--force", *extra],
        check=True,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    wall = time.perf_counter() - t0
    return wall, json.loads((Path(out) / "summary.json").read_text())


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--runs", type=int, nargs="+", default=[1000, 10000], help="Monte Carlo runs")
    p.add_argument("--repeat", type=int, default=5, help="measurements of each (≥ 5)")
    p.add_argument("--seed", type=int, default=1, help="numpy's seed (auvnav keeps its default)")
    p.add_argument("--auvnav", type=Path, default=ROOT / "target/release/auvnav")
    a = p.parse_args()
    if a.repeat < 5:
        p.error("--repeat must be at least 5 (a median of fewer says little on a shared machine)")
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        dump = tmp / "model.json"
        auvnav_paper(a.auvnav, 1, tmp / "dump", ["--dump-model", str(dump)])
        m = Model(dump)
        study(m, 10, a.seed)  # numpy's first calls allocate; not timed
        for runs in a.runs:
            npy, av = [], []
            for _ in range(a.repeat):
                t0 = time.perf_counter()
                peer = study(m, runs, a.seed)
                npy.append(time.perf_counter() - t0)
                wall, summary = auvnav_paper(a.auvnav, runs, tmp / "out")
                av.append(wall)
            f, g = statistics.median(npy), statistics.median(av)
            print(f"paper --runs {runs}: medians of {a.repeat} interleaved measurements")
            print(f"  numpy  {f:8.3f} s   (all: {', '.join(f'{x:.3f}' for x in npy)})")
            print(f"  auvnav {g:8.3f} s   (all: {', '.join(f'{x:.3f}' for x in av)}; whole command)")
            print(f"  ratio  {f / g:8.1f} ×   (the issue's target: ≥ 20 ×)")
            print(f"  RMS_H numpy  {['%.1f' % v for v in peer['rms_horizontal_m']]} m")
            print(f"  RMS_H auvnav {['%.1f' % v for v in summary['rms_horizontal_m']]} m")
            print(f"  σ_H   numpy  {['%.1f' % v for v in peer['sigma_horizontal_m']]}, auvnav "
                  f"{['%.1f' % v for v in summary['sigma_horizontal_m']]} m")
    return 0


if __name__ == "__main__":
    sys.exit(main())
