"""The interior bias measurement of the window choice (signature/estimation/window_interior.py)
against the per-candidate fits it replaces: the stacked orthonormal projection (uniform times),
the all-degree Stieltjes fits (any times) and direct filters give the same mean squares."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from trajsig.signature import curves
from trajsig.signature.estimation import window_choice as W
from trajsig.signature.estimation import window_interior as WI
from trajsig.signature.estimation.local_fit import fit_at, fits_by_degree
from trajsig.signature.estimation.noise_level import finite_median
from trajsig.signature.estimation.ortho import windows


def _setup(n: int = 120, noise: float = 1e-3):
    c = curves.trefoil(n=n)
    x = c.xyz - c.xyz[0] + np.random.default_rng(3).normal(0.0, noise, c.xyz.shape)
    cands = W._candidates(n, (4, 5, 6, 7, 8), None)
    tables = WI._interior_tables(cands)
    centres = W._centres(n, cands, 500)
    big = max(int(tables["mr"].max()), *(m for m, _ in cands))
    return c.t, x, centres, tables, big, float(np.median(np.diff(c.t)))


def _direct(t, x, centres, tables, dt, win, bn):
    """Mean over the centres of |D(m,p) − D(m_ref,p+2)|², one pair of filters per candidate."""
    out = np.empty((tables["m"].size, 5))
    for i, (m, p, mr) in enumerate(zip(tables["m"], tables["p"], tables["mr"], strict=True)):
        diff = WI._centred_fit(win, int(m), int(p), dt) - WI._centred_fit(win, int(mr), int(p) + 2, dt)
        if bn is not None:
            diff = np.einsum("cjd,cd->cj", diff, bn)[:, :, None]
        out[i] = np.mean(np.sum(diff**2, axis=2), axis=0)
    return out


@pytest.mark.parametrize("project_on_binormal", [False, True])
def test_interior_sq_matches_direct_filters(project_on_binormal: bool) -> None:
    t, x, centres, tables, big, dt = _setup()
    win = windows(x, centres, big)
    bn = None
    if project_on_binormal:
        bn = np.random.default_rng(0).normal(size=(centres.size, 3))
        bn /= np.linalg.norm(bn, axis=1, keepdims=True)
    ref = _direct(t, x, centres, tables, dt, win, bn)
    coefs: dict = {}
    got = WI._interior_sq(x, centres, tables, dt, bn, win, coefs)
    scale = np.abs(ref).max(axis=0)  # per derivative order
    np.testing.assert_allclose(got / scale, ref / scale, rtol=1e-8, atol=1e-12)
    again = WI._interior_sq(x, centres, tables, dt, bn, win, coefs)  # from the cached projection
    np.testing.assert_array_equal(again, got)
    general = WI._interior_sq_general(t, x, centres, tables, bn, {})  # Stieltjes fits, same times
    np.testing.assert_allclose(general / scale, ref / scale, rtol=1e-7, atol=1e-10)


def test_fits_by_degree_rows_are_the_fits_of_each_degree() -> None:
    rng = np.random.default_rng(5)
    n, m = 80, 6
    t = np.arange(n) * 0.02 + rng.uniform(-0.2, 0.2, n) * 0.02
    x = np.column_stack([np.sin(4 * t), np.cos(3 * t), t**3]) + rng.normal(0, 1e-3, (n, 3))
    centres = np.arange(m, n - m)
    rows = fits_by_degree(t, x, centres, m, 10, 4)
    for p in (4, 6, 7, 10):
        scale = np.abs(rows[p]).max(axis=(0, 2), keepdims=True)  # per derivative order
        np.testing.assert_allclose(rows[p] / scale, fit_at(t, x, centres, centres, m, p, 4) / scale,
                                   rtol=1e-9, atol=1e-12)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(-1e6, 1e6, allow_nan=False), min_size=1, max_size=40))
def test_finite_median_is_numpys(values: list[float]) -> None:
    a = np.array(values)
    assert finite_median(a) == np.median(a)


def test_interior_tables_are_the_filters_norms() -> None:
    """nw, nd, amp2 from the orthonormal bases equal the norms of the least-squares filters."""
    from trajsig.signature.estimation.polyfit import uniform_weights

    cands = W._candidates(120, (4, 5, 6, 7, 8), None)
    tab = WI._interior_tables(cands)
    scale = np.arange(5)[:, None]
    for i in (0, 3, 17, 60, len(cands) - 1):
        m, p = cands[i]
        mr = WI._reference(m, p)
        full = uniform_weights(m, p)
        w = full[m] / float(m) ** scale
        wpad = np.zeros((5, 2 * mr + 1))
        wpad[:, mr - m:mr + m + 1] = w
        wr = uniform_weights(mr, p + 2)[mr] / float(mr) ** scale
        np.testing.assert_allclose(tab["nw"][i], np.sum(w**2, axis=1), rtol=1e-12)
        np.testing.assert_allclose(tab["nd"][i], np.sum((wpad - wr) ** 2, axis=1), rtol=1e-10)
        amp2 = np.sum(full[0] ** 2, axis=1) / np.sum(full[m] ** 2, axis=1)
        np.testing.assert_allclose(tab["amp2"][i], amp2, rtol=1e-12)
