"""The compiled interior measurement of the window choice (window_interior_kernel) against the
numpy one (window_interior._interior_stats), its rounding estimate (window_interior.
rounding_could_flip, ortho.near_tie_within), and the numpy fallback of choose_windows near a
tie or on noise-free data."""

from __future__ import annotations

import numpy as np
import pytest
from repo_paths import SHARED_DATA
from trajsig.signature import curves
from trajsig.signature.estimation import short_path
from trajsig.signature.estimation import window_choice as W
from trajsig.signature.estimation import window_interior as WI
from trajsig.signature.estimation.noise import extent
from trajsig.signature.estimation.ortho import windows

AUSLAN = SHARED_DATA / "trajectories" / "auslan_powerglove"


def _setup(curve, n: int, noise: float):
    c = curve(n=n)
    x = c.xyz + np.random.default_rng(n).normal(0.0, noise * extent(c.xyz), c.xyz.shape)
    x = x - x[0]
    cands = W._candidates(n, (4, 5, 6, 7, 8), None)
    tables = WI._interior_tables(cands)
    centres = W._centres(n, cands, 500)
    big = max(int(tables["mr"].max()), *(m for m, _ in cands))
    return x, centres, tables, windows(x, centres, big), float(c.t[1] - c.t[0])


CASES = [(curve, n, noise) for curve in (curves.helix, curves.trefoil) for n in (30, 200)
         for noise in (0.0, 1e-3)]
CASES += [(curves.helix, 1000, 1e-5), (curves.trefoil, 1000, 1e-3), (curves.viviani, 1000, 0.0)]  # m up to 40


@pytest.mark.parametrize(("curve", "n", "noise"), CASES)
def test_compiled_interior_matches_numpy_within_its_rounding_estimate(curve, n: int, noise: float) -> None:
    """Within half of window_interior.rounding_could_flip's estimate (8 units of eps·|x|·the basis
    weights; bench/results/short_kernel.md part 5 measured at most 2.36 units on 326 passes)."""
    x, centres, tables, win, dt = _setup(curve, n, noise)
    bn = np.random.default_rng(0).normal(size=(centres.size, 3))
    bn /= np.linalg.norm(bn, axis=1, keepdims=True)
    ca: dict = {}
    cb: dict = {}
    amplitude = float(np.max(np.abs(x)))
    for b in (None, bn):  # the first pass, then the binormal pass from the kept coefficients
        want = WI._interior_sq(x, centres, tables, dt, b, win, ca)
        got = WI._interior_sq(x, centres, tables, dt, b, win, cb, compiled=True)
        assert np.all(np.isfinite(got)) and got.shape == want.shape
        d = tables["rounding"] * (dt ** -np.arange(5.0) * amplitude)
        bound = 2.0 * np.sqrt(want) * d + d * d  # rounding_margin's estimate of |got − want|
        assert np.all(np.abs(got - want) <= 0.5 * bound)
        if noise:  # noise-free, a column's largest value can itself be near rounding (2e-9 of it at 1000)
            assert np.max(np.abs(got - want) / np.max(want, axis=0)) <= 1e-11


def test_rounding_could_flip_on_noise_free_data_not_under_noise() -> None:
    for noise in (0.0, 1e-3):
        x, centres, tables, win, dt = _setup(curves.trefoil, 200, noise)
        sigma = 1e-3 * extent(curves.trefoil(n=200).xyz) if noise else 1e-15
        sq = WI._interior_sq(x, centres, tables, dt, None, win, {})
        mse = WI._interior_mse(sq, tables, dt, 3.0 * sigma**2)
        flip = WI.rounding_could_flip(sq, (mse, tables["amp2"] * mse), tables, dt, float(np.max(np.abs(x))),
                                      slice(None))
        assert flip == (noise == 0.0)


@pytest.mark.parametrize(("curve", "n"), [(curves.helix, 200), (curves.trefoil, 100), (curves.viviani, 1000)])
def test_compiled_rounding_check_says_true_wherever_numpys_does(curve, n: int) -> None:
    """window_interior_kernel.rounding_flip_kernel against the numpy rounding_could_flip on real
    tables: noise-free (both must say True) and noisy, with noise levels around the data's."""
    seen = set()
    for noise in (0.0, 1e-4, 1e-3):
        x, centres, tables, win, dt = _setup(curve, n, noise)
        sq = WI._interior_sq(x, centres, tables, dt, None, win, {})
        amplitude = float(np.max(np.abs(x)))
        for sigma in ((1e-15,) if noise == 0.0 else (0.3, 1.0, 3.0)):
            s = sigma * noise * extent(curve(n=n).xyz) if noise else sigma
            mse = WI._interior_mse(sq, tables, dt, 3.0 * s**2)
            for used in (slice(None), slice(3, 4)):
                scores = (mse[:, used], tables["amp2"][:, used] * mse[:, used])[:1 if used.start else 2]
                want = WI.rounding_could_flip(sq[:, used], scores, tables, dt, amplitude, used)
                got = WI.rounding_could_flip(sq[:, used], scores, tables, dt, amplitude, used, True)
                assert got == want
                seen.add(want)
    assert seen == {True, False}


def test_compiled_rounding_check_sees_a_planted_tie() -> None:
    """Both checks say True for a value planted at first_best's tie threshold of a column's
    minimum, and False (as without it) when the planted value is 1e-9 further away."""
    from trajsig.signature.estimation.ortho import TIE_RTOL

    x, centres, tables, win, dt = _setup(curves.helix, 200, 1e-3)
    sq = WI._interior_sq(x, centres, tables, dt, None, win, {})
    mse = WI._interior_mse(sq, tables, dt, 3.0 * (1e-3 * extent(curves.helix(n=200).xyz)) ** 2)
    assert not WI.rounding_could_flip(sq, (mse,), tables, dt, float(np.max(np.abs(x))), slice(None))
    col = mse[:, 2]
    i = int(np.argmin(col))  # a later candidate planted at the tie threshold of the column's minimum
    k = i + 1 if i + 1 < col.size else i - 1
    for shift, expect in ((0.0, True), (1e-9, False)):
        planted = mse.copy()
        tie = (1 - TIE_RTOL) * (1 + shift)
        planted[k, 2] = col[i] * tie if k > i else col[i] / tie
        args = (sq, (planted,), tables, dt, float(np.max(np.abs(x))), slice(None))
        assert WI.rounding_could_flip(*args) == expect
        assert WI.rounding_could_flip(*args, True) == expect


def test_near_tie_within_widens_by_each_pairs_rounding() -> None:
    from trajsig.signature.estimation.ortho import TIE_RTOL, near_tie_within

    v = np.array([[2.0], [2.0 * (1 - TIE_RTOL) * (1 + 5e-10)], [7.0]])
    assert not near_tie_within(v, np.zeros_like(v))  # 5e-10 from the threshold: no tie at 1e-10
    rel = np.array([[3e-10], [3e-10], [0.0]])
    assert near_tie_within(v, rel)  # 6e-10 of rounding between the two could flip it
    assert not near_tie_within(v, np.array([[3e-10], [0.0], [0.0]]))  # 4e-10 of rounding: not
    assert near_tie_within(v, np.array([[0.0], [0.0], [1.0]]))  # 7.0 could be anywhere
    equal = np.array([[2.0], [2.0 * (1 - 1e-16)]])  # equal in exact arithmetic: no tie ...
    assert not near_tie_within(equal, np.full_like(equal, 1e-10))
    assert near_tie_within(equal, np.full_like(equal, 6e-10))  # ... unless rounding reaches TIE_RTOL
    assert not near_tie_within(np.array([[np.nan], [2.0]]), np.zeros((2, 1)))


def test_choice_falls_back_to_numpy_where_rounding_could_flip_it(monkeypatch) -> None:
    """A wrong compiled measurement changes the choice unless choose_windows falls back to numpy,
    which it does where rounding_could_flip says so (checked with a measurement far from
    numpy's: every coefficient zero)."""
    c = curves.helix(n=200)
    x = c.xyz + np.random.default_rng(2).normal(0.0, 1e-3 * extent(c.xyz), c.xyz.shape)
    with short_path.using("numpy"):
        want = W.choose_windows(c.t, x)

    def zero_stats(win, tables, n, dt, bn, coefs):
        return (np.zeros(len(tables["terms"])), np.zeros(len(tables["terms"])),
                np.zeros((len(tables["direct"]), 5)))

    monkeypatch.setattr(WI, "interior_stats_compiled", zero_stats)
    with short_path.using("compiled"):
        monkeypatch.setattr(W, "rounding_could_flip", lambda *a: False)
        assert W.choose_windows(c.t, x) != want  # the fake measurement alone misleads
        monkeypatch.setattr(W, "rounding_could_flip", lambda *a: True)
        assert W.choose_windows(c.t, x) == want


@pytest.mark.skipif(not AUSLAN.is_dir(), reason="needs ../shared/data")
def test_compiled_path_taken_on_real_signs(monkeypatch) -> None:
    """On real (noisy) signs the compiled measurement decides (no fallback) and chooses as numpy."""
    from trajsig.importers import read_auslan_sign

    flips = []
    real = W.rounding_could_flip

    def spy(*a):
        flips.append(real(*a))
        return flips[-1]

    monkeypatch.setattr(W, "rounding_could_flip", spy)
    for sign in ("andrew2/draw4.sign", "adam1/alive0.sign", "john1/cold0.sign"):
        tr = read_auslan_sign(AUSLAN / sign)
        with short_path.using("numpy"):
            want = W.choose_windows(tr.t, tr.xyz)
        with short_path.using("compiled"):
            assert W.choose_windows(tr.t, tr.xyz) == want
    assert flips == [False] * 6
