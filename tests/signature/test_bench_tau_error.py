"""bench/bench_tau_error.py's split of the τ error rests on recomputing describe's τ from the
chosen windows' fits, and on its local mean; both are checked here against describe and a
direct sum."""

from __future__ import annotations

import importlib.util
import sys

import numpy as np
import pytest
from repo_paths import REPO_ROOT
from trajsig.signature.estimation.describe import describe
from trajsig.signature.estimation.noise import extent
from trajsig.signature.estimation.polyfit import fit_columns
from trajsig.signature.trajectory import Trajectory


@pytest.fixture(scope="module")
def bench():
    sys.path.insert(0, str(REPO_ROOT / "bench"))
    try:
        path = REPO_ROOT / "bench" / "bench_tau_error.py"
        spec = importlib.util.spec_from_file_location("bench_tau_error", path)
        mod = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(mod)
        yield mod
    finally:
        sys.path.remove(str(REPO_ROOT / "bench"))


def test_refit_reproduces_describe_tau(bench, monkeypatch):
    """τ from fit_columns with the windows describe reports equals describe's τ before its
    precision-weighted smoothing (tau_smoothing, off here) on every sample outside the first
    and last max(m_j) (where the curvature edge refit acts)."""
    from trajsig.signature.estimation import tau_smoothing

    monkeypatch.setattr(tau_smoothing, "smoothing_half_width", lambda m, fraction=0.35: 0)
    c = bench.family_curve("bump", 99)
    xyz = c.xyz + np.random.default_rng(3).normal(0.0, 5e-4 * extent(c.xyz), c.xyz.shape)
    sig = describe(Trajectory(c.t, xyz))
    assert sig.params["tau_half_width"] != sig.params["half_widths"][3] or \
        sig.params["tau_degree"] != sig.params["degrees"][3]  # τ's own window is exercised
    specs = [bench._spec(sig.params, 1), bench._spec(sig.params, 2), bench._spec(sig.params, 3, tau=True)]
    d = fit_columns(c.t, xyz, specs)
    tau = bench.tau_from(d[:, 0], d[:, 1], d[:, 2])
    big = max(sig.params["half_widths"])
    core = slice(big, 99 - big)
    np.testing.assert_allclose(tau[core], sig.tau[core], rtol=1e-9, atol=1e-12)
    assert np.max(np.abs(tau[core] - c.tau[core])) > 1e-4  # noisy: the check is not vacuous


def test_local_mean_is_the_windowed_mean(bench):
    v = np.random.default_rng(0).normal(size=23)
    for r in (1, 4, 30):
        want = [v[max(0, i - r):i + r + 1].mean() for i in range(v.size)]
        np.testing.assert_allclose(bench.local_mean(v, r), want, rtol=1e-12)
