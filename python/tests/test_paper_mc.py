"""The numpy peer of ``auvnav paper``'s Monte Carlo (python/benchmarks/paper_mc.py) against the
command on the model the command dumps: the same work, so the covariance run's σ agrees to
rounding, and the two Monte Carlo RMS (different random numbers) agree within Monte Carlo
error, and each with σ (the matched case is consistent: RMS ≈ σ, NEES ≈ 2, NIS ≈ 2).

Monte Carlo error: for a horizontal error e = (δn, δe) Gaussian, Var(|e|²) ≤ 2 (E|e|²)², so the
mean of |e|² over n runs has relative standard deviation ≤ √(2/n), its square root (RMS_H)
≤ √(1/(2n)), and the difference of two independent RMS_H ≤ √(1/n) relative. The bounds below
are 4.5 of those standard deviations (5 checkpoints each: a false failure ≪ 1e-4).
"""

import json
import sys

import numpy as np
import pytest

from conftest import REPO, cargo

sys.path.insert(0, str(REPO / "python" / "benchmarks"))
import paper_mc  # noqa: E402

RUNS = 1000


@pytest.fixture(scope="module")
def both(tmp_path_factory):
    d = tmp_path_factory.mktemp("paper_mc")
    dump, out = d / "model.json", d / "out"
    cargo("paper", "--runs", str(RUNS), "--dump-model", str(dump), "--out", str(out))
    summary = json.loads((out / "summary.json").read_text())
    m = paper_mc.Model(dump)
    return m, summary, paper_mc.study(m, RUNS, seed=12345)


def test_the_dump_is_the_studys_model(both):
    m, summary, _ = both
    assert m.epochs == summary["epochs"] == 1500 and m.runs == RUNS and m.step == summary["step_s"]
    assert m.phi.shape == (1500, 13, 13) and m.h.shape == (1500, 2, 13)
    # The seed's Q_k is diagonal and drives 7 states; R drives 2 measurements.
    assert np.count_nonzero(np.diag(m.q_truth[0])) == 7
    assert np.all(m.q_truth == m.q_filter)  # the matched case


def test_covariance_run_sigma_agrees_to_rounding(both):
    _, summary, peer = both
    assert peer["times_s"] == summary["times_s"]
    for a, b in zip(peer["sigma_horizontal_m"], summary["sigma_horizontal_m"]):
        assert abs(a / b - 1.0) < 1e-6, (a, b)


def test_monte_carlo_rms_agrees_within_monte_carlo_error(both):
    _, summary, peer = both
    tol_two = 4.5 * np.sqrt(1.0 / RUNS)
    tol_one = 4.5 * np.sqrt(1.0 / (2.0 * RUNS))
    for a, b, s in zip(peer["rms_horizontal_m"], summary["rms_horizontal_m"], summary["sigma_horizontal_m"]):
        assert abs(a / b - 1.0) < tol_two, f"numpy RMS_H {a} vs auvnav {b}"
        assert abs(a / s - 1.0) < tol_one, f"numpy RMS_H {a} vs σ_H {s}"
        assert abs(b / s - 1.0) < tol_one, f"auvnav RMS_H {b} vs σ_H {s}"
    # Mean NEES_H over the epochs: each epoch's mean of n χ²(2) has sd 2/√n and the epochs are
    # strongly correlated (the error persists), so the bound is that of one epoch. The NIS is
    # white across epochs (a matched linear filter): its mean over n·K values has sd
    # 2/√(n K) ≈ 0.0016; the bound 0.02 is ≈ 12 of those.
    nees_tol = 4.5 * 2.0 / np.sqrt(RUNS)
    for s in (peer, summary):
        assert abs(s["nees_horizontal_mean"] - 2.0) < nees_tol, s["nees_horizontal_mean"]
        assert abs(s["nis_mean"] - 2.0) < 0.02, s["nis_mean"]
