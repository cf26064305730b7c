"""The compiled lane kernel of the non-uniform fits (signature/estimation/local_fit_lanes.py,
local_fit.standard_fits, local_fit.derivative_rows): fits and Gram matrices against the
normal-equation references, read back from a describe() scope."""

from __future__ import annotations

import numpy as np
import pytest
from trajsig.signature.estimation import local_fit, local_fit_kernels, local_fit_lanes
from trajsig.signature.estimation.linear_weights import fit_weights_at_reference
from trajsig.signature.estimation.polyfit import fit_at_reference, fit_columns
from trajsig.signature.estimation.weight_store import shared_weights

from tests.signature.test_weight_store import _jittered


@pytest.fixture
def compiled(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(local_fit_kernels, "ENABLED", True)
    monkeypatch.setattr(local_fit_kernels, "MIN_WORK", 0)


@pytest.mark.usefixtures("compiled")
@pytest.mark.parametrize("m", [4, 9])
def test_standard_fits_equal_the_reference_fits(m: int) -> None:
    """Columns of three degrees and every order on one half-width, from one recurrence per window
    (more samples than one lane block, edge samples included), equal the normal-equation fits."""
    n = 150
    t, x = _jittered(n, m)
    columns = [(6, 0, 0), (6, 2, 1), (5, 3, 2), (7, 4, 3), (5, 1, 4)]
    out = np.full((5, 3, n), np.inf)
    assert local_fit.standard_fits(t, x, m, columns, out)
    at = np.arange(n)
    centres = np.clip(at, m, n - 1 - m)
    for p, j, k in columns:
        ref = fit_at_reference(t, x, centres, at, m, p, j)[:, j].T
        assert np.max(np.abs(out[k] - ref)) <= 1e-10 * np.abs(ref).max()
    assert n > local_fit_lanes.LANES


def test_standard_fits_decline_below_the_compiled_size(monkeypatch: pytest.MonkeyPatch) -> None:
    """Without the kernels the call writes nothing and says so (fit_columns then fits by fit_at)."""
    monkeypatch.setattr(local_fit_kernels, "ENABLED", False)
    t, x = _jittered(60)
    out = np.zeros((1, 3, 60))
    assert not local_fit.standard_fits(t, x, 4, [(6, 1, 0)], out)
    assert not out.any()


@pytest.mark.usefixtures("compiled")
def test_fit_columns_compiled_equal_numpy_and_nan_where_singular(monkeypatch: pytest.MonkeyPatch) -> None:
    """fit_columns through the lane kernel equals its numpy path (edge fits included); a window
    of equal times is NaN in both."""
    n = 200
    t, x = _jittered(n, 4)
    t[95:118] = t[95]  # the windows around sample 106 have h = 0
    specs = [(6, 6, 1, 4, 5), (6, 6, 2, 4, 5), (6, 5, 3), (6, 7, 4, 4, 5), (5, 6, 0)]
    lanes = fit_columns(t, x, specs)
    monkeypatch.setattr(local_fit_kernels, "ENABLED", False)
    plain = fit_columns(t, x, specs)
    assert np.array_equal(np.isnan(lanes), np.isnan(plain)) and np.isnan(plain[106]).all()
    # windows that reach the equal times or the gap after them (t[117] → t[118]) but have h > 0
    # are ill-conditioned: both paths are rounding noise amplified there (~1e-9 of the column's
    # scale from the exact least squares, alike), not compared; every other sample to rounding
    ok = np.ones((n, len(specs)), dtype=bool)
    for k, spec in enumerate(specs):
        for i in range(n):
            mm = spec[3] if len(spec) > 3 and min(i, n - 1 - i) < spec[0] else spec[0]
            c = min(max(i, mm), n - 1 - mm)
            ok[i, k] = c + mm < 95 or c - mm > 118
    assert ok.sum() > 0.6 * ok.size
    scale = np.nanmax(np.where(ok[:, :, None], np.abs(plain), np.nan), axis=(0, 2), keepdims=True)
    assert np.nanmax(np.abs(lanes - plain)[ok] / np.broadcast_to(scale, plain.shape)[ok]) < 1e-12


@pytest.mark.parametrize("kernels", [False, True])
def test_gram_from_derivative_rows_equals_the_weights_gram(kernels: bool,
                                                           monkeypatch: pytest.MonkeyPatch) -> None:
    """Σ_{l ≤ min(pa, pb)} R_ja,l R_jb,l of the derivative rows equals ⟨W_a, W_b⟩ of the
    normal-equation weights of two fits of different degrees on the same windows (edge samples
    included), computed (numpy or compiled) and read back from fit_columns' pass in a scope."""
    monkeypatch.setattr(local_fit_kernels, "ENABLED", kernels)
    monkeypatch.setattr(local_fit_kernels, "MIN_WORK", 0)
    n, m = 120, 6
    t, x = _jittered(n, 7)
    at = np.array([0, 3, 6, 50, 51, 113, 119])
    centres = np.clip(at, m, n - 1 - m)
    (pa, ja), (pb, jb) = (6, 2), (5, 3)
    wa = fit_weights_at_reference(t, centres, at, m, pa, ja)
    wb = fit_weights_at_reference(t, centres, at, m, pb, jb)
    ref = np.einsum("bk,bk->b", wa, wb)
    rows = local_fit.derivative_rows(t, at, m, 6)
    got = np.einsum("lb,lb->b", rows[ja, :pb + 1], rows[jb, :pb + 1])
    assert np.max(np.abs(got - ref)) <= 1e-9 * np.abs(ref).max()
    with shared_weights(t) as store:
        fit_columns(t, x, [(m, pa, ja), (m, pb, jb)])
        stored = store.existing_moments(m)
        assert stored is not None  # the compiled pass's moments, or the numpy fit's of one degree
        assert bool(stored.inc) == kernels and (kernels or stored.p in (pa, pb))
        kept = local_fit.gram_of(t, at, m, [((pa, ja), (pb, jb)), ((pa, ja), (pa, ja))], 6)
        scoped = local_fit.derivative_rows(t, at, m, 5)
    assert scoped.shape == (5, 6, at.size)
    assert np.max(np.abs(scoped - rows[:, :6])) <= 1e-12 * np.abs(rows).max()
    assert (kept is not None) == kernels
    if kernels:
        assert np.max(np.abs(kept[0] - ref)) <= 1e-9 * np.abs(ref).max()
        norm2 = np.einsum("bk,bk->b", wa, wa)
        assert np.max(np.abs(kept[1] - norm2)) <= 1e-9 * norm2.max()


@pytest.mark.usefixtures("compiled")
def test_reference_increment_read_back_from_the_fit_pass(monkeypatch: pytest.MonkeyPatch) -> None:
    """In a scope, after fit_columns' compiled pass, reference_increment of the same positions
    comes from the increments the pass kept without a recurrence (the kernels are then not
    called), equal to the increment computed outside the scope (where the windows are not
    ill-conditioned, next to the equal times); other positions are computed."""
    n, m, p = 150, 5, 6
    t, x = _jittered(n, 9)
    t[60:75] = t[60]  # windows around sample 67 have h = 0: NaN
    at = np.concatenate([np.arange(0, n, 4), [n - 1]])
    plain = local_fit.reference_increment(t, x, at, m, p, 2, (2, 3))
    other = x + np.array([0.0, 1e-3, 0.0]) * np.arange(n)[:, None]
    plain_other = local_fit.reference_increment(t, other, at, m, p, 2, (2, 3))
    with shared_weights(t) as store:
        fit_columns(t, x, [(m, p, 1), (m, p, 2), (m, p, 3)])
        kept = store.existing_moments(m)
        assert kept is not None and kept.p >= p + 2
        got_other = local_fit.reference_increment(t, other.copy(), at, m, p, 2, (2, 3))
        monkeypatch.setattr(local_fit_kernels, "increment_kernel", None)  # must not be needed
        got = local_fit.reference_increment(t, x - x[0], at, m, p, 2, (2, 3))
    c = np.clip(at, m, n - 1 - m)
    ok = (c + m < 60) | (c - m > 75)  # windows off the equal times and the gap after them
    for a, b in ((got, plain), (got_other, plain_other)):
        for u, v in zip(a, b, strict=True):
            assert np.array_equal(np.isnan(u), np.isnan(v)) and np.isnan(v).any()
            assert np.max(np.abs(u - v)[:, ok]) <= 1e-10 * np.max(np.abs(v)[:, ok])


@pytest.mark.parametrize(("m", "p", "nb", "repeat"), [(4, 8, 64, False), (7, 6, 37, True)])
def test_fused_basis_pass_gives_the_same_bits_as_the_basis_then_its_sums(m: int, p: int, nb: int,
                                                                          repeat: bool) -> None:
    """_run_fit_basis (two passes over the window per degree, three polynomials kept) against
    _run_basis's full basis and the coefficients q_l · (x − x_c) summed in window order: every
    derivative row, leading coefficient, vanished degree and coefficient bit for bit, on jittered
    windows (a partly filled lane block; with ``repeat`` five lanes have one time, u = 0, so
    q_1 vanishes exactly there)."""
    rng = np.random.default_rng(m * 100 + p)
    w, lanes_n = 2 * m + 1, local_fit_lanes.LANES
    u = np.sort(rng.uniform(-1.0, 1.0, (w, lanes_n)), axis=0)
    if repeat:
        u[:, :5] = 0.0
    u0 = rng.uniform(-1.0, 1.0, lanes_n)
    xw = rng.normal(0.0, 1.0, (3, w, lanes_n))
    jmax = 4

    def arrays() -> list[np.ndarray]:
        return [np.full((jmax + 1, p + 1, lanes_n), np.nan), np.empty(lanes_n), np.empty(lanes_n),
                np.empty(lanes_n), np.full(lanes_n, 10**6, dtype=np.int64), np.empty((p + 1, lanes_n))]

    qd_a, acc, nrm, a_prev, bad_a, lc_a = arrays()
    q = np.empty((p + 1, w, lanes_n))
    local_fit_lanes._run_basis.compiled()(u, u0, q, qd_a, nb, p, acc, nrm, a_prev, bad_a, lc_a)
    coef_a = np.zeros((p + 1, 3, nb))
    for ell in range(p + 1):
        for d in range(3):
            for b in range(nb):
                s = 0.0
                for k in range(w):
                    s += float(q[ell, k, b]) * float(xw[d, k, b])
                coef_a[ell, d, b] = s
    qd_b, acc, nrm, a_prev, bad_b, lc_b = arrays()
    coef_b = np.empty((p + 1, 3, lanes_n))
    local_fit_lanes._run_fit_basis.compiled()(u, u0, xw, np.empty((3, w, lanes_n)), qd_b, nb, p, acc,
                                              nrm, a_prev, bad_b, lc_b, coef_b)
    assert np.array_equal(qd_a[:, :, :nb], qd_b[:, :, :nb], equal_nan=True)
    assert np.array_equal(lc_a[:, :nb], lc_b[:, :nb]) and np.array_equal(bad_a[:nb], bad_b[:nb])
    assert np.array_equal(coef_a, coef_b[:, :, :nb])
    assert np.array_equal(bad_b[:nb] == 1, np.arange(nb) < (5 if repeat else 0))
    assert np.all(np.isfinite(qd_b[:, :, :nb]))
