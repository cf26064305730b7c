"""Per-sample standard errors: the linear weights, the delta method against Monte Carlo, I/O."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from trajsig.signature import curves
from trajsig.signature.estimation.describe import describe
from trajsig.signature.estimation.linear_weights import column_weights
from trajsig.signature.estimation.noise import extent
from trajsig.signature.estimation.polyfit import fit_columns
from trajsig.signature.estimation.uncertainty import invariant_var
from trajsig.signature.signature_io import load_signature, save_signature
from trajsig.signature.signature_type import SE_CHANNELS
from trajsig.signature.trajectory import Trajectory

SPECS = [(5, 6, 1, 3, 4), (7, 6, 2, 4, 5), (4, 5, 3), (6, 7, 4, 2, 4), (9, 6, 3, 5, 6)]


@pytest.mark.parametrize("uniform", [True, False])
def test_column_weights_reproduce_fit_columns(uniform: bool) -> None:
    rng = np.random.default_rng(0)
    n = 60
    t = np.arange(n) * 0.01
    if not uniform:
        t = t + rng.uniform(-0.003, 0.003, n)
    x = rng.normal(size=(n, 3))
    cols = fit_columns(t, x, SPECS)
    start, w = column_weights(t, SPECS, np.arange(n))
    xw = np.stack([x[s:s + w.shape[2]] for s in start])
    rec = np.einsum("bkl,blc->bkc", w, xw)
    np.testing.assert_allclose(rec, cols, rtol=0, atol=1e-12 * np.abs(cols).max())


def _derivs(c: curves.CurveTruth) -> np.ndarray:
    """Exact r′..r⁗ (N, 5, 3) in time from the Frenet apparatus of the analytic curve (for the
    kernel's gradients: finite differences of the exact invariants)."""
    return fit_columns(c.t, c.xyz, [(8, 8, j) for j in range(1, 5)] + [(8, 8, 3)])


@pytest.mark.parametrize("compiled", [False, True])
def test_gradients_match_finite_differences(monkeypatch: pytest.MonkeyPatch, compiled: bool) -> None:
    """The analytic gradients: σ·|∇f| for a unit Gram on one column equals the finite-difference
    gradient norm of the invariant formulas (signature.curves._invariants), through the numpy
    blocks and through the compiled loop (delta_method._var_loop, forced from 0 samples)."""
    from trajsig.signature.curves import _invariants
    from trajsig.signature.estimation import delta_method
    from trajsig.signature.estimation.delta_method import delta_var

    monkeypatch.setattr(delta_method, "ENABLED", compiled)
    monkeypatch.setattr(delta_method, "COMPILED_MIN", 0)
    monkeypatch.setattr(delta_method, "UNLOADED_MIN", 0)  # also while numba is not imported

    c = curves.trefoil(n=60, beta=0.5)
    d = np.ascontiguousarray(_derivs(c))
    rows = np.arange(8, 52, 7)
    for col in range(4):
        gram = np.zeros((5, 5))
        gram[col, col] = 1.0
        if col == 2:  # r‴ enters κ_s, τ_s through column 2 and τ through column 4
            gram[4, 4] = gram[2, 4] = gram[4, 2] = 1.0
        out = np.sqrt(delta_var(d, gram, 1.0)).T
        for i in rows:
            g = np.zeros((4, 3))
            for ax in range(3):
                h = 1e-6 * np.linalg.norm(d[i, col])
                vals = []
                for sgn in (1.0, -1.0):
                    dd = d[i, :4].copy()
                    dd[col, ax] += sgn * h
                    vals.append(np.array(_invariants(*[dd[k][None] for k in range(4)])[:4]).ravel())
                g[:, ax] = (vals[0] - vals[1]) / (2 * h)
            np.testing.assert_allclose(out[i, :4], np.linalg.norm(g, axis=1), rtol=1e-4)


def test_standard_errors_match_monte_carlo(monkeypatch: pytest.MonkeyPatch) -> None:
    """Fixed window and known σ: the interior standard errors equal the Monte Carlo spread of
    the estimates to within 12 % (200 draws: sampling error of a std ≈ 5 %). The delta method
    alone: the local bias term of κ and τ is switched off (it is not noise)."""
    from trajsig.signature.estimation import describe as describe_mod

    monkeypatch.setattr(describe_mod, "BIAS_FACTOR", 0.0)
    c = curves.conical_helix(n=120, beta=0.4)
    sigma = 5e-4 * extent(c.xyz)
    rng = np.random.default_rng(3)
    kw = {"noise": sigma, "window": 31, "degree": 6, "max_rel_se": np.inf}
    vals, ses = [], []
    for _ in range(200):
        s = describe(Trajectory(c.t, c.xyz + rng.normal(0.0, sigma, c.xyz.shape)), **kw)
        vals.append(np.stack([s.kappa, s.kappa_s, s.tau, s.tau_s, s.speed]))
        ses.append(np.stack([getattr(s, n) for n in SE_CHANNELS]))
    ratio = np.median(np.array(ses), axis=0) / np.std(np.array(vals), axis=0)
    inner = ratio[:, 16:-16]
    assert np.all(np.abs(np.median(inner, axis=1) - 1.0) < 0.06), np.median(inner, axis=1)
    assert np.all(np.abs(inner - 1.0) < 0.25)


def test_uniform_and_general_paths_agree() -> None:
    c = curves.helix(n=80)
    d = np.ascontiguousarray(_derivs(c))
    specs = [(8, 8, j) for j in range(1, 5)] + [(8, 8, 3)]
    a = invariant_var(c.t, d, specs, 1e-3)
    t2 = c.t.copy()
    t2[1:-1] += 1e-7 * np.sin(np.arange(1, len(t2) - 1))  # non-uniform: the per-window path
    b = invariant_var(t2, d, specs, 1e-3)
    np.testing.assert_allclose(a, b, rtol=1e-3)


@pytest.mark.parametrize("ext", ["csv", "npz"])
def test_standard_errors_round_trip(tmp_path: Path, ext: str) -> None:
    c = curves.viviani(n=100)
    rng = np.random.default_rng(0)
    sig = describe(Trajectory(c.t, c.xyz + rng.normal(0, 1e-3, c.xyz.shape)))
    for n in SE_CHANNELS:
        v = getattr(sig, n)
        assert v is not None and v.shape == (100,) and np.nanmin(v) > 0
    p = tmp_path / f"s.{ext}"
    save_signature(sig, p)
    back = load_signature(p)
    for n in SE_CHANNELS:
        np.testing.assert_array_equal(getattr(back, n), getattr(sig, n))
    if ext == "csv":
        header = p.read_text().splitlines()[0].split(",")
        assert header[:11] == ["t", "kappa", "kappa_s", "tau", "tau_s", "speed", *SE_CHANNELS]
    # the slice keeps them; a file without them still reads (None)
    assert len(sig.slice(10, 20).tau_se) == 10
    old = tmp_path / f"old.{ext}"
    save_signature(sig.replace(**{n: None for n in SE_CHANNELS}), old)
    assert load_signature(old).kappa_se is None and not load_signature(old).has_se


def _held_out(n: int) -> curves.CurveTruth:
    """A Frenet–ODE curve with a pure minimum-jerk speed profile (stops at both ends), not one of
    the development curves."""
    return curves.frenet_serret_curve(
        lambda s: (0.9 + 0.4 * np.sin(0.6 * s), 0.24 * np.cos(0.6 * s)),
        lambda s: (0.35 * np.cos(0.45 * s), -0.1575 * np.sin(0.45 * s)),
        14.0, n=n, duration=3.0, beta=1.0)


def _honesty(c: curves.CurveTruth, noise: float, draws: int = 4) -> dict[str, tuple[float, float]]:
    """Per channel (κ, τ): the 2-se share and median se / median |error| over the interior (all
    but 5 samples at each end), pooled over ``draws`` noise draws; describe's defaults."""
    sigma = noise * extent(c.xyz)
    n = len(c.t)
    inner = slice(5, n - 5)
    out = {}
    for ch in ("kappa", "tau"):
        err, se = [], []
        for seed in range(draws):
            rng = np.random.default_rng(50 + seed)
            s = describe(Trajectory(c.t, c.xyz + rng.normal(0.0, sigma, c.xyz.shape)))
            err.append(np.abs(getattr(s, ch) - getattr(c, ch))[inner])
            se.append(getattr(s, ch + "_se")[inner])
        err, se = np.concatenate(err), np.concatenate(se)
        ok = np.isfinite(err)
        out[ch] = (float(np.mean(err[ok] <= 2 * se[ok])), float(np.median(se[ok]) / np.median(err[ok])))
    return out


def _assert_honest(res: dict[str, tuple[float, float]]) -> None:
    for ch, (share, ratio) in res.items():
        assert 0.85 <= share <= 0.99, (ch, share)
        assert 0.7 <= ratio <= 3.0, (ch, ratio)  # not uselessly wide, not overconfident either


@pytest.mark.parametrize("noise", [5e-4, 2e-3])
def test_standard_errors_are_honest_on_a_held_out_curve(noise: float) -> None:
    """|estimate − truth| ≤ 2 se on 85–99 % of the interior samples for κ and τ, and the bands are
    not uselessly wide (median se ≤ 3 × median error); describe's defaults, σ estimated.
    Measured here (4 draws, share / median se ÷ median error): κ 0.958 / 1.32, τ 0.938 / 2.13 at
    5e-4; κ 0.944 / 1.42, τ 0.935 / 1.09 at 2e-3 (without τ's margin ``TAU_BIAS_MARGIN``: τ
    0.888 / 1.67 and 0.896 / 0.97; the bias term before: τ 0.941 / 2.47 and 0.862 / 1.53).
    Session 13 (the τ smoothing at h = 0.5 m_τ with its own bias term B²): τ 0.910 / 2.00 at 5e-4, 0.902 /
    1.14 at 2e-3."""
    _assert_honest(_honesty(_held_out(99), noise))


def _profile(f, df):
    return lambda s: (f(s), df(s))


OTHER_FAMILIES = {
    # (κ(s), τ(s), length, n, timing β, noise): families and speed profiles not used elsewhere
    "coil_180": (_profile(lambda s: 1.5 - 0.08 * s, lambda s: np.full_like(s, -0.08)),
                 _profile(lambda s: 0.9 + 0.3 * np.sin(0.6 * s), lambda s: 0.18 * np.cos(0.6 * s)),
                 12.0, 180, 1.0, 5e-4),
    "sway_250": (_profile(lambda s: 0.5 + 0.3 * np.cos(0.9 * s), lambda s: -0.27 * np.sin(0.9 * s)),
                 _profile(lambda s: 0.6 * np.sin(0.3 * s), lambda s: 0.18 * np.cos(0.3 * s)),
                 13.0, 250, 1.0, 2e-3),
    "loop_120": (_profile(lambda s: 0.8 + 0.6 * np.sin(0.3 * s) ** 2, lambda s: 0.18 * np.sin(0.6 * s)),
                 _profile(lambda s: -0.4 + 0.5 * np.cos(0.35 * s), lambda s: -0.175 * np.sin(0.35 * s)),
                 12.0, 120, 0.6, 2e-3),
}


@pytest.mark.parametrize("name", list(OTHER_FAMILIES))
def test_standard_errors_are_honest_on_other_families(name: str) -> None:
    """The same check on curves built for it (different κ(s), τ(s), speed profiles, N 120–250),
    so the se model is not tuned to one family. Measured here (4 draws, τ share / ratio):
    coil_180 0.962 / 2.40, sway_250 0.976 / 1.98, loop_120 0.970 / 1.95 (without τ's margin:
    0.946 / 1.85, 0.950 / 1.68, 0.936 / 1.72; the bias term before,
    the square of the signed mean over ± m: 0.966 / 4.12 — fails —, 0.953 / 2.19,
    0.977 / 2.35). Session 13 (h = 0.5 m_τ and the smoothing's bias term B²): 0.968 / 2.69, 0.978 /
    2.27, 0.968 / 2.17
    (with a rule choosing h among 0.35, 0.5, 0.7, 1.0 × m_τ the coil's ratio reached 3.20: the
    error falls with a wider smoothing, the se's fit-bias part does not)."""
    kap, tau, length, n, beta, noise = OTHER_FAMILIES[name]
    c = curves.frenet_serret_curve(kap, tau, length, n=n, duration=3.0, beta=beta)
    _assert_honest(_honesty(c, noise))


def test_max_rel_se_rule() -> None:
    """τ is NaN where its error bar is wider than max_rel_se × √(κ² + τ²); with inf every defined
    τ is kept (and still honest); a straight line keeps τ undefined (κ = 0 exactly)."""
    c = _held_out(99)
    rng = np.random.default_rng(1)
    traj = Trajectory(c.t, c.xyz + rng.normal(0.0, 5e-4 * extent(c.xyz), c.xyz.shape))
    strict, loose, off = (describe(traj, max_rel_se=r) for r in (0.3, 1.0, np.inf))
    fin = [np.mean(np.isfinite(s.tau[5:94])) for s in (strict, loose, off)]
    assert fin[0] < fin[1] < fin[2] and fin[2] == 1.0
    rel = strict.tau_se / np.hypot(strict.kappa, strict.tau)
    assert np.all(rel[np.isfinite(strict.tau)] <= 0.3)
    np.testing.assert_array_equal(strict.flags["tau_undefined"], ~np.isfinite(strict.tau))
    err = np.abs(off.tau - c.tau)[5:94]
    assert 0.85 <= np.mean(err <= 2 * off.tau_se[5:94]) <= 0.99
    t = np.linspace(0, 1, 50)
    line = describe(Trajectory(t, np.column_stack([t, 2 * t, -t])), max_rel_se=np.inf)
    assert np.all(np.isnan(line.tau)) and np.all(np.isnan(line.tau_se))
    with pytest.raises(Exception, match="max_rel_se"):
        describe(traj, max_rel_se=0.0)


def test_max_rel_se_option_and_cli(tmp_path: Path) -> None:
    from trajsig.signature.estimation.options import DescribeOptions
    from trajsig.signature.trajectory_io import save_trajectory

    from trajsig.cli import main

    o = DescribeOptions(max_rel_se=1.5)
    assert DescribeOptions.from_json(o.to_json()) == o and "max_rel_se" not in DescribeOptions().to_json()
    src = tmp_path / "traj.csv"
    c = _held_out(99)
    save_trajectory(Trajectory(c.t, c.xyz + np.random.default_rng(2).normal(0, 1e-3, c.xyz.shape)), src)
    out = tmp_path / "sig.csv"
    assert main(["describe", str(src), "-o", str(out), "--max-rel-se", "inf"]) == 0
    assert np.all(np.isfinite(load_signature(out).tau[5:94]))
    with pytest.raises(SystemExit):  # argparse: one-line usage error, exit status 2
        main(["describe", str(src), "-o", str(tmp_path / "b.csv"), "--max-rel-se", "-1"])
    assert not (tmp_path / "b.csv").exists()


def test_joint_standard_errors() -> None:
    """Joint estimator: the window evaluation reproduces joint_signature, and the delta-method
    standard errors match the Monte Carlo spread (300 draws, within 10 % in the median)."""
    from trajsig.signature.estimation.joint import LOST, _window_channels, joint_se, joint_signature

    c = curves.trefoil(n=80)
    r = joint_signature(c.t, c.xyz)
    p = c.xyz - c.xyz[40]
    idx = np.arange(LOST, 80 - LOST)[:, None] + np.arange(-LOST, LOST + 1)[None, :]
    v = _window_channels(p[idx], c.t[idx[:, 4]] - c.t[idx[:, 2]])
    ref = np.column_stack([r.kappa, r.kappa_s, r.tau, r.tau_s, r.speed])
    np.testing.assert_allclose(v, ref, rtol=1e-12)
    sigma, rng = 1e-4, np.random.default_rng(0)
    draws = []
    for _ in range(300):
        q = joint_signature(c.t, c.xyz + rng.normal(0, sigma, c.xyz.shape))
        draws.append(np.column_stack([q.kappa, q.kappa_s, q.tau, q.tau_s, q.speed]))
    ratio = np.median(joint_se(c.t, c.xyz, sigma) / np.std(np.array(draws), axis=0), axis=0)
    assert np.all(np.abs(ratio - 1) < 0.1), ratio
    sig = describe(Trajectory(c.t, c.xyz + rng.normal(0, sigma, c.xyz.shape)), "joint", noise=sigma)
    assert sig.kappa_se is not None and np.all(np.isfinite(sig.kappa_se))


def test_report_median_relative_se() -> None:
    from trajsig.pipeline.figures import median_relative_se

    c = curves.helix(n=120)
    sig = describe(Trajectory(c.t, c.xyz + np.random.default_rng(4).normal(0, 1e-3, c.xyz.shape)))
    rel = median_relative_se(sig)
    for ch in ("kappa", "kappa_s", "tau", "tau_s", "speed"):
        v, se = getattr(sig, ch), getattr(sig, ch + "_se")
        ok = np.isfinite(v) & np.isfinite(se)
        assert rel[ch] == pytest.approx(np.median(se[ok] / np.abs(v[ok])))
    assert median_relative_se(sig.replace(kappa_se=None)) is None


@pytest.mark.parametrize(("n", "specs", "step"), [(400, [(12, 6, 3, 7, 4)], 2), (1500, [(20, 7, 2, 9, 5)], 4),
                                                 (700, [(12, 6, 3, 7, 4), (12, 5, 2, 7, 4)], 3)])
def test_uniform_bias_differences_match_the_weights(n: int, specs: list, step: int) -> None:
    """The uniform path of the bias term (cached filters, one blocked matrix product for the
    interior, shared by the fits of one grid) gives the same fit-minus-reference differences and
    noise gains as the explicit weights of :func:`column_weights` at every evaluated sample."""
    from trajsig.signature.estimation.bias_term import _bias_differences, local_positions, reference_spec
    from trajsig.signature.estimation.polyfit import span

    rng = np.random.default_rng(2)
    t = 0.5 + np.arange(n) * 0.02
    x = np.cumsum(rng.normal(size=(n, 3)), axis=0) + 100.0
    big = span([specs[0], reference_spec(specs[0])])
    at = np.concatenate([np.arange(big), np.arange(big, n - big, step), np.arange(n - big, n)])
    got = _bias_differences(t, local_positions(x), specs, at, step, True)
    assert len(got) == len(specs)
    for spec, (diff, gain2) in zip(specs, got, strict=True):
        start, w = column_weights(t, [spec, reference_spec(spec)], at)
        wd = w[:, 0] - w[:, 1]
        want = np.einsum("bl,blc->bc", wd, (x - x[0])[start[:, None] + np.arange(wd.shape[1])])
        np.testing.assert_allclose(diff, want.T, rtol=0, atol=1e-10 * np.abs(want).max())
        np.testing.assert_allclose(gain2, np.sum(wd**2, axis=1), rtol=1e-12)


@pytest.mark.parametrize(("n", "big", "step"), [(50, 7, 3), (400, 20, 7), (47, 20, 4), (100, 12, 2)])
@pytest.mark.parametrize("close", [False, True])
def test_grid_interpolation_is_np_interp(n: int, big: int, step: int, close: bool) -> None:
    """The interpolation from the grid samples (open: the bias terms' grid; closed: the delta
    method's, with the last interior sample) gives np.interp's bits, row by row."""
    from trajsig.signature.estimation.se_grid import grid_samples, interpolate_grid

    at = grid_samples(n, big, step, close)
    assert at.size < n and (n - big - 1 in at) == (close or (n - 2 * big - 1) % step == 0)
    vals = np.random.default_rng(n).uniform(0.0, 1e-3, (3, at.size))
    vals[2, big:] = 0.5  # constant after the head (the speed's interior): the filled path
    want = np.stack([np.interp(np.arange(n), at, v) for v in vals])
    np.testing.assert_array_equal(interpolate_grid(vals, n, big, step, close), want)
    np.testing.assert_array_equal(interpolate_grid(vals[1], n, big, step, close), want[1])
    np.testing.assert_array_equal(interpolate_grid(vals, n, big, step, close, root=True), np.sqrt(want))


@pytest.mark.parametrize("chunk", [1, 5, 13])
def test_grid_interpolation_by_chunks_is_np_interp(chunk: int, monkeypatch: pytest.MonkeyPatch) -> None:
    """Chunks of the regular grid smaller than the grid (the 10⁶-sample case): still np.interp's
    bits, and with ``root`` exactly their square roots."""
    from trajsig.signature.estimation import se_grid

    monkeypatch.setattr(se_grid, "_CHUNK", chunk)
    n, big, step = 400, 20, 7
    at = se_grid.grid_samples(n, big, step, True)
    vals = np.random.default_rng(chunk).uniform(0.0, 1e-3, (2, at.size))
    want = np.stack([np.interp(np.arange(n), at, v) for v in vals])
    np.testing.assert_array_equal(se_grid.interpolate_grid(vals, n, big, step, True), want)
    rooted = se_grid.interpolate_grid(vals, n, big, step, True, root=True)
    np.testing.assert_array_equal(rooted, np.sqrt(want))


def test_tau_se_keeps_a_margin_for_the_scatter_of_the_bias_term() -> None:
    """Interior τ (not flagged ``edge``) on the made-up test curve of bench_polyfit's accuracy
    table (n = 150, noise 5e-4 × extent, 12 draws): within 2 se on 85–99 % of the samples, bands
    not uselessly wide. Measured (session 13, h = 0.5 m_τ with the smoothing's own bias term B²):
    share 0.884, median se / median error 1.26 (without B² at h = 0.40 m_τ: 0.849, fails).
    Before the τ smoothing: share 0.871 with the τ margin (``TAU_BIAS_MARGIN`` = 0.35),
    0.809 without it (the unbiased but scattered squared-bias estimate; fails)."""
    c = curves.frenet_serret_curve(
        lambda s: (0.9 + 0.4 * np.cos(0.6 * s), -0.24 * np.sin(0.6 * s)),
        lambda s: (-0.3 + 0.25 * np.sin(0.9 * s), 0.225 * np.cos(0.9 * s)), length=11.0, n=150, beta=0.6)
    sigma = 5e-4 * extent(c.xyz)
    err, se = [], []
    for seed in range(12):
        x = c.xyz + np.random.default_rng(50 + seed).normal(0.0, sigma, c.xyz.shape)
        s = describe(Trajectory(c.t, x))
        inner = ~s.flags["edge"] & np.isfinite(s.tau)
        err.append(np.abs(s.tau - c.tau)[inner])
        se.append(s.tau_se[inner])
    err, se = np.concatenate(err), np.concatenate(se)
    share = float(np.mean(err <= 2 * se))
    assert 0.85 <= share <= 0.99, share
    assert np.median(se) <= 3 * np.median(err)


@pytest.mark.parametrize("radius", [0, 2, 20, 6000])
def test_reach_is_the_two_searches(radius: int, monkeypatch) -> None:
    """The bias averages' reach (guessed and checked above 4096 samples) selects exactly the samples
    of the two binary searches it replaces, short and long, at the ends and inside, on the
    evaluation grids (where the guess holds) and on irregular samples (where it is searched)."""
    from trajsig.signature.estimation import bias_term
    from trajsig.signature.estimation.bias_term import _reach

    monkeypatch.setattr(bias_term, "_REACH_SEARCH_MAX", 0)  # the guess at every size
    rng = np.random.default_rng(radius)
    from trajsig.signature.estimation.se_grid import grid_samples

    grids = [grid_samples(n, big, step, close) for n, big, step, close in
             ((100_000, 40, 7, False), (100_000, 40, 7, True), (20_000, 12, 3, True), (5000, 3, 2, False))]
    random = [np.unique(np.concatenate([[0, n - 1], rng.integers(0, n, b)]))
              for n, b in ((3000, 500), (100_000, 20_000))]
    wide = [np.arange(5000), np.arange(0, 10_000, 2)]  # a reach of more than every sample
    for ag in [*grids, *random, np.array([5]), *wide]:  # the evaluation grids (the guess) and others
        lo, hi = _reach(ag, radius)
        np.testing.assert_array_equal(lo, np.searchsorted(ag, ag - radius, side="left"))
        np.testing.assert_array_equal(hi, np.searchsorted(ag, ag + radius, side="right"))


def test_weights_gram_is_the_pairwise_products() -> None:
    """The non-uniform Gram matrices (samples last, a repeated column computed once) equal
    ⟨W_a, W_b⟩ of every pair of columns, the repeated one included."""
    from trajsig.signature.estimation.local_fit_gram import weights_gram

    rng = np.random.default_rng(4)
    specs = [(4, 6, 1), (4, 6, 2), (4, 6, 3), (4, 6, 4), (4, 6, 3)]
    w = rng.standard_normal((37, 5, 9))
    w[:, 4] = w[:, 2]  # the same spec gives the same weights
    got = weights_gram(w, specs)
    np.testing.assert_allclose(got, np.einsum("bkl,bql->kqb", w, w), rtol=1e-13, atol=1e-13)
    assert got.shape == (5, 5, 37)


@pytest.mark.parametrize("specs", [[(4, 6, 2), (4, 6, 3)], [(7, 6, 2, 4, 4), (7, 6, 3, 4, 4)],
                                   [(2, 3, 2), (6, 5, 3, 2, 3)]])
def test_nonuniform_bias_differences_match_the_weights(specs: list) -> None:
    """Jittered times: the fit-minus-reference differences from the reference's extra
    orthonormal terms (one increment for the specs of one fit; main and edge windows; a
    reference on a wider window, (2, 3) → (3, 5), by the weights) equal those of the explicit
    weights of :func:`column_weights` of the fit and its reference, and so do the noise gains."""
    from trajsig.signature.estimation.bias_term import _bias_differences, local_positions, reference_spec

    rng = np.random.default_rng(5)
    n = 300
    t = np.cumsum(rng.uniform(0.8, 1.2, n)) * 0.02
    x = np.cumsum(rng.normal(size=(n, 3)), axis=0) + 100.0
    at = np.arange(n)
    got = _bias_differences(t, local_positions(x), specs, at, 1, False)
    for spec, (diff, gain2) in zip(specs, got, strict=True):
        start, w = column_weights(t, [spec, reference_spec(spec)], at)
        wd = w[:, 0] - w[:, 1]
        want = np.einsum("bl,blc->cb", wd, (x - x[0])[start[:, None] + np.arange(wd.shape[1])])
        np.testing.assert_allclose(diff, want, rtol=0, atol=1e-9 * np.abs(want).max())
        np.testing.assert_allclose(gain2, np.sum(wd**2, axis=1), rtol=1e-9)


@pytest.mark.parametrize("n, jitter", [(3000, 0.0), (300, 0.2)])
def test_bias_channel_is_the_bias_part(monkeypatch: pytest.MonkeyPatch, n: int, jitter: float) -> None:
    """``standard_errors(..., bias_channel=k)`` (describe's own arguments; uniform times on the
    evaluation grid, jittered at every sample): the same standard errors, and b2 the squared-bias
    part of channel k: 0 for κ_s, τ_s and speed, > 0 somewhere for κ and τ, and se[:, k]² − b2
    the square of the standard errors without the bias terms (bias_factor 0) at every evaluated
    sample."""
    from trajsig.signature.estimation import describe as describe_mod
    from trajsig.signature.estimation.se_grid import grid_samples, grid_step
    from trajsig.signature.estimation.uncertainty import standard_errors

    got = {}
    monkeypatch.setattr(describe_mod, "standard_errors", lambda *a, **k: got.setdefault("a", (a, k)) and
                        standard_errors(*a, **k))
    c = curves.helix(n=n, turns=1.5 * n / 200, duration=6.0 * n / 200, beta=0.0)
    rng = np.random.default_rng(4)
    t = c.t + rng.uniform(-jitter, jitter, n) * (c.t[1] - c.t[0])
    xyz = np.column_stack([np.interp(t, c.t, c.xyz[:, k]) for k in range(3)])
    describe(Trajectory(t, xyz + rng.normal(0.0, 5e-4 * extent(xyz), xyz.shape)))
    (t, xyz, derivs, specs, bias, sigma, factor), kw = got["a"]
    kw = {k: v for k, v in kw.items() if k != "bias_channel"}
    se = standard_errors(t, xyz, derivs, specs, bias, sigma, factor, **kw)
    bare = standard_errors(t, xyz, derivs, specs, bias, sigma, 0.0, **kw)
    step = grid_step(min(s[0] for s in specs)) if jitter == 0.0 else 1
    at = grid_samples(n, max(s[0] for s in specs), step, close=True)
    assert at.size < n if jitter == 0.0 else at.size == n
    for k in range(5):
        se_k, b2 = standard_errors(t, xyz, derivs, specs, bias, sigma, factor, bias_channel=k, **kw)
        np.testing.assert_array_equal(se_k, se)
        assert b2.shape == (n,)
        if k in (1, 3, 4):
            assert not b2.any()
            continue
        assert np.all(b2 >= 0) and np.nanmax(b2) > 0
        ok = np.isfinite(se[at, k])
        np.testing.assert_allclose((se[:, k] ** 2 - b2)[at][ok], (bare[:, k] ** 2)[at][ok], rtol=1e-9, atol=0)


def test_bias_window_means_by_slices_are_the_gathers() -> None:
    """The bias averages over a regular grid's bulk by slices of the running sums give the same
    bits as gathering each sample's reach, on the evaluation grid and on irregular samples."""
    from trajsig.signature.estimation.bias_term import _reach, _window_means
    from trajsig.signature.estimation.se_grid import grid_samples

    rng = np.random.default_rng(6)
    for ag in (grid_samples(50_000, 40, 7)[40:-40], np.unique(rng.integers(0, 50_000, 9000))):
        lo, hi = _reach(ag, 20)
        c = np.concatenate([np.zeros((2, 1)), np.cumsum(rng.normal(size=(2, ag.size)), axis=1)], axis=1)
        got = np.empty((2, ag.size))
        _window_means(c, lo, hi, got)
        np.testing.assert_array_equal(got, np.maximum((c[:, hi] - c[:, lo]) / (hi - lo), 0.0))


@pytest.mark.parametrize("length, radius", [(40, 2), (120, 20), (5, 2), (4, 2), (3, 5), (1, 0), (41, 20)])
def test_bias_run_means_are_the_local_means(length: int, radius: int) -> None:
    """A run of consecutive samples: the mean of each sample's reach (± radius, clipped to the run)
    computed sample by sample, and the same bits as the searched reaches (:func:`_window_means`)."""
    from trajsig.signature.estimation.bias_term import _reach, _run_means, _window_means

    rng = np.random.default_rng(length + 100 * radius)
    e = rng.normal(size=(2, length)) ** 2 - 0.3  # some negative means: clipped at 0
    c = np.concatenate([np.zeros((2, 1)), np.cumsum(e, axis=1)], axis=1)
    got = np.full((2, length), np.nan)
    _run_means(c, length, radius, got)
    want = np.array([[max(e[f, max(k - radius, 0):k + radius + 1].mean(), 0.0) for k in range(length)]
                     for f in range(2)])
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-14)
    lo, hi = _reach(np.arange(1000, 1000 + length), radius)
    same = np.empty((2, length))
    _window_means(c, lo, hi, same)
    np.testing.assert_array_equal(got, same)


@pytest.mark.parametrize("n, big, m, step", [(200, 40, 40, 7), (2000, 40, 28, 5), (60, 40, 38, 7)])
def test_bias_local_means_of_both_ends_at_once(n: int, big: int, m: int, step: int) -> None:
    """The first and last m samples of a bias grid, two runs of consecutive samples of one length,
    averaged in one stacked pass: the bits of each run's own running sums and run means, and
    the mean of each sample's reach (± EDGE_BIAS_RADIUS within its run; the interior ± m/2)."""
    from trajsig.signature.estimation import bias_term
    from trajsig.signature.estimation.bias_term import _local_means, _run_means
    from trajsig.signature.estimation.se_grid import grid_samples

    at = grid_samples(n, big, step)
    e = np.random.default_rng(n).normal(size=(2, at.size)) ** 2 - 0.3
    got = _local_means(at, e, m, n)
    r = bias_term.EDGE_BIAS_RADIUS
    cut0, cut1 = (int(c) for c in np.searchsorted(at, [m, n - m])) if 2 * m <= n else (
        int(np.searchsorted(at, n // 2)),) * 2
    for a, z in ((0, cut0), (cut1, at.size)):
        c = np.concatenate([np.zeros((2, 1)), np.cumsum(e[:, a:z], axis=1)], axis=1)
        own = np.empty((2, z - a))
        _run_means(c, z - a, r, own)
        np.testing.assert_array_equal(got[:, a:z], own)
    for k, s in enumerate(at):
        reach = r if (k < cut0 or k >= cut1) else int(bias_term.BIAS_RADIUS * m)
        group = slice(0, cut0) if k < cut0 else (slice(cut1, at.size) if k >= cut1 else slice(cut0, cut1))
        sel = np.abs(at[group] - s) <= reach
        np.testing.assert_allclose(got[:, k], np.maximum(e[:, group][:, sel].mean(axis=1), 0.0),
                                   rtol=1e-12, atol=1e-14)


def test_same_views_repeats_only_the_same_memory() -> None:
    """Two views of one column become one indexed array (the same object); columns that only share
    the buffer, or overlap shifted by a sample, stay separate."""
    from trajsig.signature.estimation.delta_method import same_views

    base = np.arange(5 * 3 * 40, dtype=np.float64).reshape(5, 3, 40).transpose(2, 0, 1)  # (N, K, 3)
    flat = np.arange(200, dtype=np.float64)
    cols = [base[:, 1], base[:, 3], base[:, 2], base[:, 3], flat[:120].reshape(40, 3),
            flat[1:121].reshape(40, 3)]
    for index in (slice(None), np.array([0, 3, 7, 39]), slice(2, 30, 3)):
        out = same_views(cols, index)
        assert out[3] is out[1] and len({id(o) for o in out}) == 5
        for c, o in zip(cols, out, strict=True):
            np.testing.assert_array_equal(o, c[index])
