"""The standard errors on the evaluation grid (signature.estimation.se_grid) against evaluating
every sample: the same values up to the interpolation, exact at the grid, refined at stops."""

from __future__ import annotations

from functools import partial

import numpy as np
import pytest
from trajsig.signature import curves
from trajsig.signature.estimation import describe as describe_module
from trajsig.signature.estimation import se_grid
from trajsig.signature.estimation import uncertainty as unc
from trajsig.signature.estimation.describe import describe
from trajsig.signature.estimation.noise import extent
from trajsig.signature.trajectory import Trajectory

FIELDS = ("kappa_se", "kappa_s_se", "tau_se", "tau_s_se", "speed_se")


def _every_sample(monkeypatch: pytest.MonkeyPatch, traj: Trajectory) -> dict[str, np.ndarray]:
    """describe()'s standard errors with the delta method evaluated at every sample (step 1)."""
    with monkeypatch.context() as mp:
        mp.setattr(describe_module, "standard_errors", partial(unc.standard_errors, step=1))
        sig = describe(traj)
    return {f: getattr(sig, f) for f in FIELDS}


def _noisy_helix(n: int, stop: int = 0) -> Trajectory:
    c = curves.helix(n=n, turns=1.5 * n / 200, duration=6.0 * n / 200, beta=0.0)
    xyz = c.xyz
    if stop:  # the hand rests for ``stop`` samples in the middle
        xyz = np.vstack([xyz[:n // 2], np.repeat(xyz[n // 2:n // 2 + 1], stop, axis=0), xyz[n // 2:]])
    rng = np.random.default_rng(3)
    sigma = 5e-4 * extent(curves.helix(n=200, beta=0.0).xyz)
    return Trajectory(np.arange(xyz.shape[0]) * (c.t[1] - c.t[0]), xyz + rng.normal(0.0, sigma, xyz.shape))


@pytest.mark.parametrize("stop", [0, 40])
def test_grid_standard_errors_match_every_sample(monkeypatch: pytest.MonkeyPatch, stop: int) -> None:
    """Uniform helix of 6000 samples (window half-widths 19–40: grid step 4–7), with and
    without a stop of 40 samples: every standard error within 4 % of the evaluation at every
    sample, 99 % of them within 1.2 % (measured, worst channel τ_s: max 1.2e-2 / 2.3e-2, p99
    8.1e-3 / 7.8e-3), the same NaN pattern; and the grid really skips samples (step > 1)."""
    traj = _noisy_helix(6000, stop)
    sig = describe(traj)
    assert se_grid.grid_step(min(sig.params["half_widths"])) > 1
    full = _every_sample(monkeypatch, traj)
    for f in FIELDS:
        a, b = getattr(sig, f), full[f]
        np.testing.assert_array_equal(np.isfinite(a), np.isfinite(b))
        ok = np.isfinite(b)
        rel = np.abs(a[ok] / b[ok] - 1.0)
        assert rel.max() <= 4e-2 and np.percentile(rel, 99) <= 1.2e-2, (f, rel.max(), np.percentile(rel, 99))


def test_without_refinement_the_stop_is_smeared(monkeypatch: pytest.MonkeyPatch) -> None:
    """The refinement is what keeps the stop right: without it the interpolated error bars next
    to the stop are off by far more than 4 % (measured: κ 0.85, τ 0.95, κ_s 6e3 relative)."""
    traj = _noisy_helix(6000, 40)
    full = _every_sample(monkeypatch, traj)
    monkeypatch.setattr(unc, "fast_change", lambda at, var: at[:0])
    sig = describe(traj)
    worst = 0.0
    for f in FIELDS[:4]:
        a, b = getattr(sig, f), full[f]
        ok = np.isfinite(a) & np.isfinite(b)
        worst = max(worst, float(np.max(np.abs(a[ok] / b[ok] - 1.0))))
    assert worst > 0.3
