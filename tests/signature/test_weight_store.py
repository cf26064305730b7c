"""Non-uniform fit weights shared within a describe() (signature/estimation/weight_store.py) and
the compiled per-window kernels (local_fit_kernels.py): the same values as the numpy path and
as the normal-equation references."""

from __future__ import annotations

import numpy as np
import pytest
from trajsig.signature.estimation import local_fit, local_fit_kernels
from trajsig.signature.estimation.linear_weights import column_weights, fit_weights_at_reference
from trajsig.signature.estimation.polyfit import fit_at_reference, fit_columns
from trajsig.signature.estimation.weight_store import shared_weights


def _jittered(n: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    t = np.arange(n) * 0.01 + rng.uniform(-0.3, 0.3, n) * 0.01
    x = np.column_stack([np.sin(3 * t), np.cos(2 * t), t**2]) + rng.normal(0, 1e-3, (n, 3))
    return t, x


@pytest.mark.parametrize("compiled", [False, True])
@pytest.mark.parametrize(("m", "p"), [(4, 6), (7, 5)])
def test_stored_weights_and_their_extension_match_the_reference(m: int, p: int, compiled: bool,
                                                                monkeypatch: pytest.MonkeyPatch) -> None:
    """The fit (m, p) computed in a scope, then (m, p + 2) continuing its recurrence from the
    stored tail, then (m, p + 2) read back: each equals the normal-equation weights, with the
    numpy path and with the compiled kernel (which writes into the store and keeps tails too)."""
    monkeypatch.setattr(local_fit_kernels, "ENABLED", compiled)
    monkeypatch.setattr(local_fit_kernels, "MIN_WORK", 0)
    n = 300
    t, _ = _jittered(n, m)
    at = np.arange(n)
    centres = np.clip(at, m, n - 1 - m)
    with shared_weights(t) as store:
        for deg in (p, p + 2, p + 2):
            got = local_fit.fit_weights(t, centres, at, m, deg, (0, 2, 4))
            for i, j in enumerate((0, 2, 4)):
                ref = fit_weights_at_reference(t, centres, at, m, deg, j)
                assert np.max(np.abs(got[:, i] - ref)) <= 1e-10 * np.abs(ref).max()
        assert store.entry(m, p).has_tail.all() and store.entry(m, p + 2).has_tail.all()
    if compiled:
        assert local_fit_kernels.rows_kernel.is_compiled


def test_shared_fits_equal_the_unshared_ones() -> None:
    """fit_columns and column_weights inside a scope (weights shared, fits as w·x) equal the same
    calls outside (fits by projection), edge fits included."""
    n = 400
    t, x = _jittered(n, 5)
    specs = [(6, 6, 1, 4, 5), (6, 6, 2, 4, 5), (5, 7, 3), (6, 6, 4, 4, 5)]
    plain = fit_columns(t, x, specs)
    _, w_plain = column_weights(t, specs, np.arange(n))
    with shared_weights(t):
        shared = fit_columns(t, x, specs)
        _, w_shared = column_weights(t, specs, np.arange(n))
    scale = np.abs(plain).max(axis=(0, 2), keepdims=True)
    assert np.max(np.abs(shared - plain) / scale) < 1e-11
    assert np.max(np.abs(w_shared - w_plain)) <= 1e-12 * np.abs(w_plain).max()


def test_compiled_kernels_match_numpy(monkeypatch: pytest.MonkeyPatch) -> None:
    """Above MIN_WORK the numba kernels run; their fits, weights and fits of every degree equal
    the numpy path (and the normal-equation reference) to rounding."""
    n, m, p = 250, 5, 7
    t, x = _jittered(n, 2)
    at = np.arange(n)
    centres = np.clip(at, m, n - 1 - m)
    monkeypatch.setattr(local_fit_kernels, "ENABLED", False)  # the numpy path
    numpy_fit = local_fit.fit_at(t, x, centres, at, m, p, 4)
    numpy_w = local_fit.fit_weights(t, centres, at, m, p, (1, 3))
    numpy_deg = local_fit.fits_by_degree(t, x, centres, m, p, 4)
    with shared_weights(t):
        numpy_shared = local_fit.fit_at(t, x, centres, at, m, p, 4)  # stored weights, numpy w·x
    monkeypatch.setattr(local_fit_kernels, "ENABLED", True)
    monkeypatch.setattr(local_fit_kernels, "MIN_WORK", 0)
    fit = local_fit.fit_at(t, x, centres, at, m, p, 4)
    w = local_fit.fit_weights(t, centres, at, m, p, (1, 3))
    deg = local_fit.fits_by_degree(t, x, centres, m, p, 4)
    with shared_weights(t):
        shared = local_fit.fit_at(t, x, centres, at, m, p, 4)  # compiled weights and w·x
    assert local_fit_kernels.fits_kernel.is_compiled
    ref = fit_at_reference(t, x, centres, at, m, p)
    scale = np.abs(ref).max(axis=(0, 2), keepdims=True)
    assert np.max(np.abs(fit - ref) / scale) < 1e-10
    assert np.max(np.abs(fit - numpy_fit) / scale) < 1e-12
    assert np.max(np.abs(shared - numpy_shared) / scale) < 1e-12
    assert np.max(np.abs(w - numpy_w)) <= 1e-12 * np.abs(numpy_w).max()
    dscale = np.abs(numpy_deg).max(axis=(0, 1, 3), keepdims=True)
    assert np.max(np.abs(deg - numpy_deg) / dscale) < 1e-12


def test_singular_windows_are_nan_in_both_paths(monkeypatch: pytest.MonkeyPatch) -> None:
    """A window with repeated times (fewer distinct times than the degree needs) gives NaN."""
    t = np.arange(40) * 0.01
    t[10:20] = t[10]  # ten equal times: the window around sample 15 has h = 0
    x = np.random.default_rng(0).normal(size=(40, 3))
    centres = np.array([15])
    monkeypatch.setattr(local_fit_kernels, "ENABLED", False)
    got = local_fit.fit_at(t, x, centres, centres, 4, 6, 2)
    assert np.isnan(got).all()
    assert np.isnan(local_fit.fit_weights(t, centres, centres, 4, 6, (0, 2))).all()
    monkeypatch.setattr(local_fit_kernels, "ENABLED", True)
    monkeypatch.setattr(local_fit_kernels, "MIN_WORK", 0)
    assert np.isnan(local_fit.fit_at(t, x, centres, centres, 4, 6, 2)).all()
    assert np.isnan(local_fit.fit_weights(t, centres, centres, 4, 6, (0, 2))).all()


@pytest.mark.parametrize("compiled", [False, True])
@pytest.mark.parametrize("scoped", [False, True])
def test_reference_increment_is_the_difference_of_the_two_fits(compiled: bool, scoped: bool,
                                                               monkeypatch: pytest.MonkeyPatch) -> None:
    """reference_increment gives D_ref − D and ‖w_ref − w‖² of the degree p and p + 2 fits on the
    same windows (normal-equation references), from a scope's stored tails or from scratch, with
    the numpy path and the compiled kernel; edge samples (off-centre windows) included."""
    monkeypatch.setattr(local_fit_kernels, "ENABLED", compiled)
    monkeypatch.setattr(local_fit_kernels, "MIN_WORK", 0)
    n, m, p = 200, 5, 6
    t, x = _jittered(n, 3)
    at = np.concatenate([np.arange(0, n, 3), [n - 1]])
    centres = np.clip(at, m, n - 1 - m)
    d_ref = fit_at_reference(t, x, centres, at, m, p + 2) - fit_at_reference(t, x, centres, at, m, p)
    if scoped:
        with shared_weights(t) as store:
            local_fit.fit_at(t, x, np.clip(np.arange(n), m, n - 1 - m), np.arange(n), m, p, 4)
            entry = store.existing(m, p)
            assert entry.has_tail.all()
            diff, gain2 = local_fit.reference_increment(t, x.T.copy().T, at, m, p, 2, (2, 3))
            for tail in (entry.tail_q, entry.tail_qd, entry.tail_a):  # the tails are what it reads
                tail *= 1.5
            bent, _ = local_fit.reference_increment(t, x.T.copy().T, at, m, p, 2, (2, 3))
            assert not np.allclose(bent, diff)
    else:
        diff, gain2 = local_fit.reference_increment(t, x, at, m, p, 2, (2, 3))
    for i, j in enumerate((2, 3)):
        scale = np.abs(d_ref[:, j]).max()
        assert np.max(np.abs(diff[i] - d_ref[:, j])) <= 1e-9 * scale
        wd = (fit_weights_at_reference(t, centres, at, m, p + 2, j)
              - fit_weights_at_reference(t, centres, at, m, p, j))
        g_ref = np.sum(wd**2, axis=1)
        assert np.max(np.abs(gain2[i] - g_ref)) <= 1e-9 * g_ref.max()


def test_compiled_fits_in_a_scope_come_with_their_weights(monkeypatch: pytest.MonkeyPatch) -> None:
    """A compiled fit of samples not yet stored computes the weights and the fits in one pass
    (no read-back through local_fit._apply): the same fits as from the stored weights, and the
    weights stored for the next consumer."""
    monkeypatch.setattr(local_fit_kernels, "MIN_WORK", 0)
    n, m, p = 120, 4, 6
    t, x = _jittered(n, 4)
    at = np.arange(n)
    centres = np.clip(at, m, n - 1 - m)
    with shared_weights(t) as store:
        local_fit.fit_weights(t, centres, at, m, p, (0,))  # the weights alone
        read_back = local_fit.fit_at(t, x, centres, at, m, p, 4)  # w·x from the store
    def no_read_back(*args: object) -> None:
        raise AssertionError("fits read back from the store")
    monkeypatch.setattr(local_fit, "_apply", no_read_back)
    with shared_weights(t) as store:
        fused = local_fit.fit_at(t, x, centres, at, m, p, 4)
        assert store.existing(m, p).have.all()
        w = local_fit.fit_weights(t, centres, at, m, p, (0, 2))
    assert np.array_equal(fused, read_back)
    assert np.max(np.abs(w - local_fit._weights(t, centres, at, m, p, (0, 2)))) == 0.0
