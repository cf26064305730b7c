"""The window rule's small scans: the tie-breaking candidate scan (ortho.first_best, numpy and
compiled) against a plain sequential scan, and the noise level's differences of every order
(noise_level._stencils_by_order) against each order computed on its own, bit for bit."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from trajsig.signature.estimation import noise_level as NL
from trajsig.signature.estimation.ortho import first_best


def _sequential_first_best(vals: np.ndarray) -> np.ndarray:
    """The rule written out: scan each column in order, a candidate wins only if it beats the
    best so far by more than a relative 1e-9 (NaN never wins)."""
    out = np.full(vals.shape[1], -1, dtype=np.int64)
    for j in range(vals.shape[1]):
        best = np.inf
        for i in range(vals.shape[0]):
            v = vals[i, j]
            if not np.isnan(v) and v < best * (1 - 1e-9):
                best, out[j] = v, i
    return out


@settings(max_examples=100, deadline=None)
@given(st.integers(1, 40), st.integers(1, 6), st.integers(0, 2**32 - 1))
def test_first_best_is_the_sequential_scan(k: int, j: int, seed: int) -> None:
    rng = np.random.default_rng(seed)
    vals = rng.choice([0.0, 1.0, 1.0 + 1e-12, 1.0 - 2e-9, 2.0, 0.5, np.inf, np.nan], size=(k, j))
    vals = np.where(rng.random((k, j)) < 0.5, rng.random((k, j)), vals)  # mix exact ties and spread
    np.testing.assert_array_equal(first_best(vals), _sequential_first_best(vals))
    np.testing.assert_array_equal(first_best(vals, compiled=True), _sequential_first_best(vals))


@settings(max_examples=200, deadline=None)
@given(st.integers(1, 40), st.integers(1, 6), st.integers(0, 2**32 - 1))
def test_near_tie_kernel_is_the_numpy_check(k: int, j: int, seed: int) -> None:
    """ortho.near_tie_kernel (used once the short kernels are compiled) against the numpy path,
    on values with planted pairs at, near and off first_best's tie threshold."""
    from trajsig.signature.estimation.ortho import TIE_RTOL, _near_tie_numpy, near_tie_kernel

    rng = np.random.default_rng(seed)
    vals = rng.choice([0.0, -1.0, 1.0, 2.0, 0.5, np.inf, np.nan], size=(k, j))
    vals = np.where(rng.random((k, j)) < 0.6, rng.random((k, j)), vals)
    for _ in range(int(rng.integers(0, 4))):
        a, b, c = rng.integers(0, k), rng.integers(0, k), rng.integers(0, j)
        vals[b, c] = vals[a, c] * (1 - TIE_RTOL) * (1 + rng.choice([0.0, 5e-11, 2e-10, -2e-10, 1e-9]))
    got = near_tie_kernel.compiled()(np.ascontiguousarray(vals), 1.0 - TIE_RTOL, 1e-10)
    assert got == _near_tie_numpy(vals, 1e-10)


def test_first_best_keeps_the_earlier_of_near_ties() -> None:
    vals = np.array([[3.0, np.nan], [1.0, np.nan], [1.0 - 5e-10, np.nan], [1.0 - 2e-9, np.nan]])
    np.testing.assert_array_equal(first_best(vals), [3, -1])  # 5e-10 is a tie, 2e-9 is not
    np.testing.assert_array_equal(first_best(vals, compiled=True), [3, -1])


def test_stencils_by_order_are_each_order_bit_for_bit() -> None:
    rng = np.random.default_rng(3)
    for n in (12, 200, NL.MAX_NOISE_WINDOWS + 5):  # the last crosses the stencil cap at k = 5
        xyz = rng.normal(size=(n, 3)).cumsum(axis=0)
        xyz[n // 3] = np.nan
        t = np.cumsum(rng.uniform(0.5, 1.5, n))
        for times in (None, t):
            got = list(NL._stencils_by_order(times, xyz, range(2, 11)))
            for k, e in zip(range(2, 11), got, strict=True):
                want = NL._difference_stencils(times, xyz, k)
                assert np.array_equal(e, want, equal_nan=True), (n, times is None, k)


def test_windows_are_the_samples_around_each_centre() -> None:
    from trajsig.signature.estimation.ortho import windows

    x = np.random.default_rng(4).normal(size=(50, 3))
    centres = np.array([5, 6, 20, 44])
    win = windows(x, centres, 5)  # (11, 4·3), centre-major columns
    for k in range(-5, 6):
        for c, centre in enumerate(centres):
            assert np.array_equal(win[k + 5, 3 * c:3 * c + 3], x[centre + k])
