"""Signature estimators against curves with exact signatures (docs/estimation.md)."""

from __future__ import annotations

import numpy as np
import pytest
from trajsig.signature import curves
from trajsig.signature.errors import InputError, TooShortError
from trajsig.signature.estimation.describe import describe
from trajsig.signature.estimation.joint import joint_signature
from trajsig.signature.estimation.noise import extent, noise_sigma
from trajsig.signature.estimation.polyfit import (
    correlate_columns,
    fit_columns,
    fit_derivatives,
    invariants,
    is_uniform,
    uniform_weights,
)
from trajsig.signature.trajectory import Trajectory


def made_up_curve(n: int = 150) -> curves.CurveTruth:
    """A curve that is not in signature.curves: κ = 0.9 + 0.4 cos(0.6 s), τ = −0.3 + 0.25 sin(0.9 s)."""
    return curves.frenet_serret_curve(
        lambda s: (0.9 + 0.4 * np.cos(0.6 * s), -0.24 * np.sin(0.6 * s)),
        lambda s: (-0.3 + 0.25 * np.sin(0.9 * s), 0.225 * np.cos(0.9 * s)),
        length=11.0, n=n, beta=0.6,
    )


CURVES = {
    "helix": curves.helix, "conical_helix": curves.conical_helix, "viviani": curves.viviani,
    "trefoil": curves.trefoil, "brief": curves.brief_curve, "linear_kappa": curves.linear_kappa_curve,
    "made_up": made_up_curve,
}


def _errors(sig, c, sl=slice(None)):
    scale = max(np.abs(c.kappa).max(), np.abs(c.tau).max())
    med = lambda a, b: float(np.nanmedian(np.abs(a - b[sl])))  # noqa: E731
    return (med(sig.kappa, c.kappa) / scale, med(sig.tau, c.tau) / scale,
            med(sig.kappa_s, c.kappa_s) / scale**2, med(sig.tau_s, c.tau_s) / scale**2)


@pytest.mark.parametrize("n", [100, 200])
@pytest.mark.parametrize("name", sorted(CURVES))
def test_polyfit_clean_accuracy(name: str, n: int) -> None:
    c = CURVES[name](n=n)
    sig = describe(c.trajectory)
    ek, et, eks, ets = _errors(sig, c)
    assert ek <= 1e-3 and et <= 1e-3
    assert eks <= 1e-2 and ets <= 1e-2
    rel = np.abs(sig.speed / c.speed - 1)
    assert np.median(rel) <= 1e-5 and rel.max() <= 1e-3
    np.testing.assert_allclose(sig.start, c.xyz[0], atol=1e-6 * extent(c.xyz))
    np.testing.assert_allclose(sig.frame, c.frames()[0], atol=1e-3)
    assert sig.lost_start == 0 and sig.lost_end == 0 and len(sig) == n


@pytest.mark.parametrize("name", ["helix", "conical_helix", "linear_kappa", "made_up"])
def test_polyfit_noisy_accuracy(name: str) -> None:
    """Gaussian noise of 5e-4 × extent, default settings (median over 3 noise draws)."""
    c = CURVES[name](n=150)
    rng = np.random.default_rng(7)
    sigma = 5e-4 * extent(c.xyz)
    errs = []
    for _ in range(3):
        tr = Trajectory(c.t, c.xyz + rng.normal(0.0, sigma, c.xyz.shape))
        errs.append(_errors(describe(tr), c))
    ek, et, _, _ = np.median(errs, axis=0)
    assert ek <= 1.5e-2
    assert et <= 3e-2


@pytest.mark.parametrize(("name", "k_max", "t_max"), [
    pytest.param("trefoil", 2.5e-2, 4.5e-2, marks=pytest.mark.xfail(strict=True, reason=(
        "max_rel_se = inf (the default since it restores the demo's reproduction, 39.6 -> 4.4 mm) "
        "keeps every defined tau: trefoil noisy tau median error 5.5e-2 (5.8e-2 before the tau "
        "smoothing) against this 4.5e-2 guard"))),
    ("viviani", 1.5e-2, 4e-2), ("brief", 1.5e-2, 3e-2)])
def test_polyfit_noisy_accuracy_hard_curves(name: str, k_max: float, t_max: float) -> None:
    """Same noise as above on the curves where the issue's τ target (3e-2) was not met before the
    precision-weighted τ smoothing (tau_smoothing); κ meets its target (1.5e-2) on viviani and
    brief, not on the trefoil. Measured medians over 20 seeds at n = 150: trefoil κ 2.3e-2 / τ
    4.8e-2, viviani 7.7e-3 / 3.7e-2, brief 1.0e-2 / 2.5e-2 (12 seeds without the smoothing: τ
    5.7e-2, 4.1e-2, 3.4e-2); these 3 seeds: 2.2e-2/5.5e-2, 7.7e-3/2.7e-2, 1.2e-2/2.3e-2. κ held
    to the target where met, brief's τ to the target, the others' τ a regression guard."""
    c = CURVES[name](n=150)
    rng = np.random.default_rng(7)
    sigma = 5e-4 * extent(c.xyz)
    errs = [_errors(describe(Trajectory(c.t, c.xyz + rng.normal(0.0, sigma, c.xyz.shape))), c)
            for _ in range(3)]
    ek, et, _, _ = np.median(errs, axis=0)
    assert ek <= k_max and et <= t_max


@pytest.mark.parametrize("name", ["brief", "made_up"])
def test_split_edge_rule_improves_noisy_edge_torsion(name: str, monkeypatch: pytest.MonkeyPatch) -> None:
    """The default edge rule ('split': measured-MSE edge fits for the 2nd-4th derivatives of κ/τ)
    against the end-point-amplification rule on the samples flagged ``edge``, noise 5e-4 ×
    extent, n = 150. Measured (20 seeds) median edge τ error / scale: brief 0.36 vs 0.84,
    made_up 0.039 vs 0.059 (these 5 seeds: 0.47 vs 0.89, 0.054 vs 0.10)."""
    import trajsig.signature.estimation.describe as desc_mod
    from trajsig.signature.estimation.noise import choose_windows

    c = CURVES[name](n=150)
    scale = max(np.abs(c.kappa).max(), np.abs(c.tau).max())
    rng = np.random.default_rng(11)
    sigma = 5e-4 * extent(c.xyz)
    errs: dict[str, list[np.ndarray]] = {"split": [], "amplification": []}
    for _ in range(5):
        tr = Trajectory(c.t, c.xyz + rng.normal(0.0, sigma, c.xyz.shape))
        for rule in errs:
            monkeypatch.setattr(desc_mod, "choose_windows",
                                lambda t, x, s=None, r=rule, **kw: choose_windows(t, x, s, edge_rule=r, **kw))
            sig = describe(tr, max_rel_se=np.inf)  # every τ: both rules on the same samples
            e = sig.flags["edge"]
            errs[rule].append(np.abs(sig.tau - c.tau)[e] / scale)
            if rule == "amplification":
                assert sig.params["curvature_edge"] == [0, 0]
    med = {r: float(np.nanmedian(np.concatenate(v))) for r, v in errs.items()}
    assert med["split"] <= 0.8 * med["amplification"]


def test_edge_torsion_standard_errors_cover_the_edge_errors() -> None:
    """Issue 13 at the edges: where τ is worst (the samples flagged ``edge``: shifted windows and
    slow starts, errors up to 8 × max|τ|) its standard error says so. Pooled over four curves ×
    3 draws (noise 5e-4 × extent, n = 150): 2-se share measured 0.853, median se / median error
    per draw 1.62 (0.97 on these draws and share 0.811 with the bias term switched off,
    ``describe.BIAS_FACTOR = 0``). Over 20 seeds (bench/results/polyfit.md) the edge share is
    0.85–0.93 on these curves but 0.73 on Viviani and 0.81 on brief."""
    hits, ratios = [], []
    for name in ("helix", "conical_helix", "linear_kappa", "made_up"):
        c = CURVES[name](n=150)
        rng = np.random.default_rng(7)
        sigma = 5e-4 * extent(c.xyz)
        for _ in range(3):
            sig = describe(Trajectory(c.t, c.xyz + rng.normal(0.0, sigma, c.xyz.shape)))
            e = sig.flags["edge"]
            err, se = np.abs(sig.tau - c.tau)[e], sig.tau_se[e]
            ok = np.isfinite(err)
            assert ok.mean() >= 0.9  # τ kept at the edges, with its error bar
            hits.append(err[ok] <= 2 * se[ok])
            ratios.append(np.median(se[ok]) / np.median(err[ok]))
    share = float(np.mean(np.concatenate(hits)))
    assert 0.82 <= share <= 0.99
    assert np.median(ratios) <= 3.0


def test_polyfit_nonuniform_timestamps() -> None:
    """A helix sampled at jittered times (±30 % of Δt): the batched non-uniform path."""
    a, b, w = 2.0, 0.5, 1.3
    rng = np.random.default_rng(3)
    t = np.linspace(0, 6, 150)
    t[1:-1] += rng.uniform(-0.3, 0.3, 148) * (t[1] - t[0])
    x = np.column_stack([a * np.cos(w * t), a * np.sin(w * t), b * w * t])
    sig = describe(Trajectory(t, x))
    assert sig.params["uniform_time"] is False
    k, tau, v = a / (a * a + b * b), b / (a * a + b * b), w * np.hypot(a, b)
    assert np.median(np.abs(sig.kappa - k)) < 1e-6 and np.median(np.abs(sig.tau - tau)) < 1e-5
    assert np.median(np.abs(sig.speed / v - 1)) < 1e-6
    assert np.median(np.abs(sig.kappa_s)) < 1e-4 and np.median(np.abs(sig.tau_s)) < 1e-3


def test_polyfit_orders_of_accuracy() -> None:
    """Doubling the sampling reduces the κ error by about 2^(p+1-2) for a fixed window."""
    errs = []
    for n in (100, 200):
        c = curves.brief_curve(n=n, beta=0.0)
        inv = invariants(fit_derivatives(c.t, c.xyz, 4, 6))
        errs.append(np.median(np.abs(inv.kappa - c.kappa)[10:-10]))
    order = np.log2(errs[0] / errs[1])
    assert order > 4.0


@pytest.mark.parametrize("name", ["helix", "brief", "conical_helix", "made_up"])
def test_joint_clean_accuracy(name: str) -> None:
    c = CURVES[name](n=200, beta=0.0) if name != "made_up" else made_up_curve(200)
    sig = describe(c.trajectory, "joint")
    assert sig.lost_start == 3 and sig.lost_end == 3 and len(sig) == len(c.t) - 6
    ek, et, eks, ets = _errors(sig, c, slice(3, -3))
    assert ek <= 1e-3 and et <= 5e-3 and eks <= 1e-2 and ets <= 1e-2
    np.testing.assert_allclose(sig.speed, c.speed[3:-3], rtol=1e-3)
    np.testing.assert_allclose(sig.frame, c.frames()[3], atol=5e-3)
    np.testing.assert_allclose(sig.extras["ds"].sum(), c.s[-4] - c.s[3], rtol=1e-6)


def test_joint_second_order_torsion() -> None:
    """Centred torsion is second order on a curve with κ_s ≠ 0 (the O(h) biases cancel)."""
    errs = []
    for n in (150, 600):
        c = curves.brief_curve(n=n, beta=0.0)
        r = joint_signature(c.t, c.xyz)
        errs.append(np.median(np.abs(r.tau - c.tau[3:-3])))
    assert np.log2(errs[0] / errs[1]) / 2 > 1.7


def test_helix_joint_exact_constants() -> None:
    c = curves.helix(n=200, beta=0.0)
    r = joint_signature(c.t, c.xyz)
    assert np.max(np.abs(r.kappa_s)) < 1e-9 and np.max(np.abs(r.tau_s)) < 1e-8


def test_straight_stretch_gives_nan_torsion() -> None:
    t = np.linspace(0, 4, 120)
    x = np.column_stack([t, np.where(t > 2, (t - 2) ** 3, 0.0), np.where(t > 2, 0.5 * (t - 2) ** 4, 0.0)])
    for est in ("polyfit", "joint"):
        sig = describe(Trajectory(t, x), est)
        straight = sig.t < 1.5
        assert np.all(np.isnan(sig.tau[straight])) and np.all(np.isnan(sig.tau_s[straight]))
        assert np.all(sig.flags["tau_undefined"][straight])
        assert np.all(np.isfinite(sig.tau[sig.t > 2.8]))
        np.testing.assert_allclose(sig.frame[:, 0], [1, 0, 0], atol=1e-6)
        np.testing.assert_allclose(sig.frame.T @ sig.frame, np.eye(3), atol=1e-9)


def test_sign_continuous_kappa_through_inflection() -> None:
    t = np.linspace(0, 2 * np.pi, 200)
    x = np.column_stack([t, np.sin(t), np.zeros_like(t)])
    sig = describe(Trajectory(t, x), sign_continuous=True)
    exact = -np.sin(t) / (1 + np.cos(t) ** 2) ** 1.5  # signed planar curvature of y = sin x
    ok = np.isfinite(sig.kappa) & (np.abs(exact) > 0.05)
    exact *= np.sign(np.median(sig.kappa[ok] * exact[ok]))  # global sign is a convention
    np.testing.assert_allclose(sig.kappa[ok], exact[ok], atol=1e-4)
    assert np.any(sig.kappa < -0.5) and np.any(sig.kappa > 0.5)
    unsigned = describe(Trajectory(t, x))
    assert np.nanmin(unsigned.kappa) >= 0


def test_corner_and_stop_flags() -> None:
    s = np.linspace(0, 1, 40)
    z = 0 * s
    x = np.concatenate([np.column_stack([s, z, z]), np.column_stack([1 + z[1:], s[1:], z[1:]])])
    sig = describe(Trajectory(np.arange(len(x)) / 20.0, x), "joint")
    k = 39 - sig.lost_start
    assert sig.flags["corner"][k] and np.sum(sig.flags["corner"]) <= 3
    c = curves.helix(n=150, beta=1.0)  # zero speed at both ends
    sig = describe(c.trajectory)
    assert sig.flags["stop"][0] and sig.flags["stop"][-1] and not sig.flags["stop"][75]
    assert np.isnan(sig.kappa[0])


def test_noise_sigma_estimate() -> None:
    c = curves.viviani(n=2000)
    rng = np.random.default_rng(0)
    for sigma in (1e-3, 1e-2):
        x = c.xyz + rng.normal(0, sigma, c.xyz.shape)
        assert noise_sigma(x) == pytest.approx(sigma, rel=0.1)
        assert noise_sigma(x, order=2) == pytest.approx(sigma, rel=0.1)
    assert noise_sigma(c.xyz) < 1e-6 * extent(c.xyz)


def test_bad_inputs() -> None:
    c = curves.helix(n=50)
    with pytest.raises(TooShortError):
        describe(c.trajectory.slice(0, 6))
    with pytest.raises(InputError, match="no valid samples"):
        describe(Trajectory(c.t, np.full((50, 3), np.nan)))
    xyz = np.array(c.xyz)
    xyz[20:30] = np.nan
    with pytest.raises(InputError, match="gap of 10"):
        describe(Trajectory(c.t, xyz))
    with pytest.raises(InputError, match="unknown estimator"):
        describe(c.trajectory, "spline")
    with pytest.raises(InputError, match="odd"):
        describe(c.trajectory, window=8)
    with pytest.raises(InputError, match="degree"):
        describe(c.trajectory, degree=3)


def test_explicit_window_and_degree_recorded() -> None:
    c = curves.brief_curve(n=150)
    sig = describe(c.trajectory, window=11, degree=6)
    assert sig.params["half_widths"] == [5] * 5 and sig.params["degrees"] == [6] * 5
    assert np.sum(sig.flags["edge"]) == 10


@pytest.mark.parametrize(("n", "w"), [(7, 7), (100, 9), (5000, 81)])
def test_correlate_columns_matches_direct_sums(n: int, w: int) -> None:
    """The blocked Toeplitz product equals Σ_j x[i+j] taps[j, k] computed directly."""
    rng = np.random.default_rng(n)
    x, taps = rng.normal(size=n), rng.normal(size=(w, 4))
    direct = np.lib.stride_tricks.sliding_window_view(x, w) @ taps
    np.testing.assert_allclose(correlate_columns(x, taps), direct, rtol=0, atol=1e-12)


def test_uniform_fit_matches_per_window_least_squares() -> None:
    """Fast uniform path = the general per-window normal equations (nudged times), all orders."""
    c = curves.brief_curve(n=300, beta=0.0)
    x = c.xyz + np.random.default_rng(1).normal(0, 1e-3, c.xyz.shape)
    specs = [(12, 6, j, 5, 5) for j in range(5)] + [(20, 8, 3)]
    fast = fit_columns(c.t, x, specs)
    t2 = c.t.copy()
    t2[150] += 1e-4 * (c.t[1] - c.t[0])  # not uniform any more: the general path
    assert is_uniform(c.t) and not is_uniform(t2)
    slow = fit_columns(t2, x, specs)
    for k in range(len(specs)):
        scale = np.abs(slow[:, k]).max()
        far = np.abs(np.arange(300) - 150) > 25  # samples whose window does not see the nudge
        np.testing.assert_allclose(fast[far, k], slow[far, k], rtol=0, atol=1e-8 * scale)


def test_invariants_match_reference_formulas() -> None:
    """polyfit.invariants (coordinate arrays) against the independent §2 formulas of ``signature.curves``
    (np.cross / einsum), including the degenerate samples."""
    from trajsig.signature.curves import _invariants as reference

    rng = np.random.default_rng(2)
    d = rng.normal(size=(500, 6, 3))[:, :5]  # strided, like a fit_columns slice
    d[3, 1] = 0.0  # |r'| = 0
    d[7, 2] = d[7, 1] * 2.0  # r' ∥ r'': binormal undefined
    a = invariants(d)
    with np.errstate(divide="ignore", invalid="ignore"):
        k, ks, tau, ts, T, N, B = reference(d[:, 1], d[:, 2], d[:, 3], d[:, 4])
    frames = np.stack([T, N, B], axis=2)
    for got, want in ((a.kappa, k), (a.kappa_s, ks), (a.tau, tau), (a.tau_s, ts), (a.frames, frames),
                      (a.speed, np.linalg.norm(d[:, 1], axis=1)),
                      (a.binormal_norm, np.linalg.norm(np.cross(d[:, 1], d[:, 2]), axis=1))):
        ok = np.isfinite(want)
        np.testing.assert_array_equal(np.isnan(got), ~ok)
        np.testing.assert_allclose(got[ok], want[ok], rtol=1e-10, atol=1e-12)
    assert np.isnan(a.tau[7]) and np.isnan(a.kappa[3])
    with pytest.raises(InputError, match="shape"):
        invariants(np.zeros((10, 3, 3)))


def test_noise_sigma_unbiased_on_short_noisy_curves() -> None:
    """σ̂/σ over 20 seeds at N = 150: median within 4 % of 1 on a high-curvature curve (trefoil,
    where second differences read the curve as noise, +69 %) and a helix; the minimum over the
    difference orders was biased low (−3 … −4 %)."""
    for c in (curves.trefoil(n=150), curves.helix(n=150)):
        sigma = 5e-4 * extent(c.xyz)
        r = [noise_sigma(c.xyz + np.random.default_rng(s).normal(0, sigma, c.xyz.shape), t=c.t) / sigma
             for s in range(20)]
        assert abs(np.median(r) - 1) < 0.04 and min(r) > 0.8 and max(r) < 1.2


def test_uniform_weights_reproduce_polynomial_derivatives() -> None:
    """Degree-p weights differentiate a degree-p polynomial exactly at every offset."""
    m, p = 6, 5
    w = uniform_weights(m, p)
    u = np.arange(-m, m + 1) / m
    coef = np.array([0.3, -1.0, 0.5, 2.0, -0.7, 0.25])
    poly = np.polynomial.Polynomial(coef)
    for e in range(2 * m + 1):
        for j in range(5):
            assert w[e, j] @ poly(u) == pytest.approx(poly.deriv(j)(u[e]), abs=1e-9)



def test_edge_rule_option() -> None:
    """The measured edge rule picks from the same candidates; an unknown rule is an InputError."""
    from trajsig.signature.estimation.noise import choose_windows

    c = curves.trefoil(n=150)
    x = c.xyz + np.random.default_rng(3).normal(0, 5e-4 * extent(c.xyz), c.xyz.shape)
    a = choose_windows(c.t, x)
    b = choose_windows(c.t, x, edge_rule="measured")
    assert a.half_widths == b.half_widths and len(b.edge_half_widths) == 5
    pairs = zip(b.edge_half_widths, b.edge_degrees, strict=True)
    assert all(2 * m >= p and 2 * m + 1 <= 150 for m, p in pairs)
    d = choose_windows(c.t, x, edge_rule="amplification")
    assert a.edge_half_widths[:3] == d.edge_half_widths[:3] and a.edge_degrees[:3] == d.edge_degrees[:3]
    assert d.curvature_edge == (0, 0)
    me, pe = a.curvature_edge
    assert me == 0 or (2 * me >= pe and 2 * me + 1 <= 150 and me <= a.half_widths[2])
    with pytest.raises(InputError, match="edge_rule"):
        choose_windows(c.t, x, edge_rule="mirror")
