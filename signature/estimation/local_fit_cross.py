"""Gram matrices of non-uniform fit columns on windows of different half-widths, from what the
fit passes keep: no weights and no second basis.

Column a is the order-j_a derivative of the degree-p_a fit over the standard window L of
half-width m_a, column b the order-j_b derivative of the degree-p_b fit over the standard window
S of a smaller half-width m_b (S ⊂ L: standard windows are nested). With the orthonormal bases
q^L_l of L and R^L_{j,l} = q_l^{L(j)}(u₀)/h^j (:func:`local_fit.derivative_rows`),
W_a = Σ_{l ≤ p_a} R^L_{j_a,l} q^L_l, so ⟨W_a, W_b⟩ = Σ_l R^L_{j_a,l} ⟨q^L_l, W_b⟩, and
⟨q^L_l, W_b⟩ is the order-j_b derivative at the sample of the degree-p_b fit over S of the
polynomial q^L_l itself:

- for l ≤ p_b the fit reproduces it: ⟨q^L_l, W_b⟩ = R^L_{j_b,l};
- for l = p_b + 1, q^L_l = β q^S_l + (a polynomial of degree ≤ p_b), β the ratio of the leading
  coefficients in t of q^L_l and q^S_l; the fit removes q^S_l (orthogonal to every degree ≤ p_b
  on S), so ⟨q^L_l, W_b⟩ = R^L_{j_b,l} − β R^S_{j_b,l}.

Hence, for p_a ≤ p_b + 1 (nonuni19's identity, docs/performance.md),
⟨W_a, W_b⟩ = Σ_{l ≤ p_a} R^L_{j_a,l} R^L_{j_b,l} − [p_a = p_b + 1] R^L_{j_a,p_a} β R^S_{j_b,p_a},
with β = (lc^L / lc^S)·(h_S / h_L)^{p_a} (lc the leading coefficients in u = (t − t_c)/h). The
fit pass of L keeps the sum and R^L_{j_a,p_a}·lc^L per pair, the pass of S keeps
R^S_{j_b,p_b+1}/lc^S per column, both keep 1/h and the vanished degrees
(:func:`local_fit_lanes.lane_fits_kernel`); :func:`cross_gram` combines them. Where a window is
singular the value is NaN as with the weights; where S holds at most p_b + 1 distinct times (its
q^S_{p_b+1} vanishes in exact arithmetic and is rounding noise in floating point: the identity
does not apply) the caller computes the weights' Gram.
The moments live with the describe() call's :func:`~.weight_store.shared_weights` scope.
"""

from __future__ import annotations

import weakref
from collections.abc import Iterable, Sequence

import numpy as np
from trajsig.signature.estimation.weight_store import WeightStore, active_store

BigKey = tuple[int, int, int, int, int, int]
"""(m_a, p_a, j_a, m_b, p_b, j_b): a column on the larger windows against one on the smaller."""
SmallKey = tuple[int, int, int]
"""(m_b, p_b, j_b): a column on the smaller windows of some pair."""


class CrossMoments:
    """The cross-window moments of one scope (module docstring), every array (N,) in samples."""

    def __init__(self) -> None:
        self.big: dict[BigKey, tuple[np.ndarray, np.ndarray]] = {}  # (Σ R^L R^L, R^L_{j_a,p_a}·lc^L)
        self.small: dict[SmallKey, np.ndarray] = {}  # R^S_{j_b,p_b+1} / lc^S
        self.hinv: dict[int, np.ndarray] = {}  # 1/h of the standard windows of half-width m (1/s)
        self.bad: dict[int, np.ndarray] = {}  # lowest vanished degree per sample, half-width m
        self.steps: np.ndarray | None = None  # (N,) distinct times among t[:i+1], minus one

    def distinct(self, t: np.ndarray, at: np.ndarray | slice, m: int) -> np.ndarray:
        """The number of distinct times in the standard window of half-width m of each sample
        ``at`` (``t`` non-decreasing)."""
        if self.steps is None:
            self.steps = np.concatenate([[0], np.cumsum(np.diff(t) > 0)])
        n = t.shape[0]
        c = np.clip(np.arange(n)[at], m, n - 1 - m)
        return 1 + self.steps[c + m] - self.steps[c - m]


_SCOPES: weakref.WeakKeyDictionary[WeightStore, CrossMoments] = weakref.WeakKeyDictionary()


def supported(big: tuple[int, int, int], small: tuple[int, int, int]) -> bool:
    """Whether the pair of main fits big = (m_a, p_a, j_a), small = (m_b, p_b, j_b) (m_a > m_b,
    both orders ≥ 1) has the identity: p_a ≤ p_b + 1 and S supports degree p_b + 1."""
    (ma, pa, ja), (mb, pb, jb) = big, small
    return ma > mb and ja >= 1 and jb >= 1 and pa <= pb + 1 and pb + 1 <= 2 * mb


def requests(columns: Iterable[tuple[int, int, int]]) -> dict[int, tuple[list[BigKey], list[SmallKey]]]:
    """Per half-width m, what its fit pass should keep for the cross-window pairs of the main
    fits ``columns`` ((m, p, j), ...; orders ≥ 1 only count): the pairs where it is the larger
    window and the columns where it is the smaller (only pairs with the identity, :func:`supported`)."""
    cols = sorted({(int(m), int(p), int(j)) for m, p, j in columns if j >= 1})
    out: dict[int, tuple[list[BigKey], list[SmallKey]]] = {}
    for a in cols:
        for b in cols:
            if supported(a, b):
                out.setdefault(a[0], ([], []))[0].append((*a, *b))
                small = out.setdefault(b[0], ([], []))[1]
                if b not in small:
                    small.append(b)
    return out


def moments_for(t: np.ndarray) -> CrossMoments | None:
    """The :class:`CrossMoments` of the scope of ``t`` (created on first use), or None outside one."""
    store = active_store()
    if store is None or store.t is not t:
        return None
    if store not in _SCOPES:
        _SCOPES[store] = CrossMoments()
    return _SCOPES[store]


def kernel_arrays(m: int, big: Sequence[BigKey], small: Sequence[SmallKey],
                  n: int) -> tuple[np.ndarray, ...]:
    """The ``xl``, ``xs`` request rows and the ``xgram``, ``xlc``, ``xse``, ``hinv`` outputs of
    :func:`~.local_fit_lanes.lane_fits_kernel` for the pass of half-width m over N samples."""
    xl = np.array([(ja, pa, jb, pb) for _, pa, ja, _, pb, jb in big], dtype=np.int64).reshape(-1, 4)
    xs = np.array([(j, p) for _, p, j in small], dtype=np.int64).reshape(-1, 2)
    return (xl, xs, np.empty((len(big), n)), np.empty((len(big), n)), np.empty((len(small), n)),
            np.empty(n))


def keep(t: np.ndarray, m: int, big: Sequence[BigKey], small: Sequence[SmallKey], xgram: np.ndarray,
         xlc: np.ndarray, xse: np.ndarray, hinv: np.ndarray, bad: np.ndarray) -> None:
    """Store what the pass of half-width m computed (:func:`kernel_arrays`) in the scope of ``t``."""
    kept = moments_for(t)
    if kept is None:
        return
    for k, key in enumerate(big):
        kept.big[key] = (xgram[k], xlc[k])
    for k, key in enumerate(small):
        kept.small[key] = xse[k]
    kept.hinv[m] = hinv
    kept.bad[m] = bad


def cross_gram(t: np.ndarray, at: np.ndarray | slice, pairs: Sequence[BigKey]) -> np.ndarray | None:
    """(len(pairs), b) ⟨W_a, W_b⟩ (1/s^(j_a + j_b)) at the samples ``at`` of the pairs
    (m_a, p_a, j_a, m_b, p_b, j_b) (m_a > m_b) of main fits on their standard windows, from the
    scope's moments (module docstring; NaN where a window is singular at its column's degree);
    None when a pair was not kept, or when at some sample the identity does not apply."""
    kept = moments_for(t)
    if kept is None or not pairs:
        return None
    size = len(range(*at.indices(t.shape[0]))) if isinstance(at, slice) else at.size
    out = np.empty((len(pairs), size))
    for k, (ma, pa, ja, mb, pb, jb) in enumerate(pairs):
        got = kept.big.get((ma, pa, ja, mb, pb, jb))
        small = kept.small.get((mb, pb, jb))
        if got is None or small is None or ma not in kept.hinv or mb not in kept.hinv:
            return None
        a, lc = got[0][at], got[1][at]
        bad_a, bad_b = kept.bad[ma][at], kept.bad[mb][at]
        if bool(np.any(kept.distinct(t, at, mb) <= pb + 1)):
            return None  # S holds at most p_b + 1 distinct times there: no identity (and rounding noise)
        if pa == pb + 1:
            ratio = kept.hinv[ma][at] / kept.hinv[mb][at]
            np.subtract(a, lc * small[at] * ratio**pa, out=out[k])
        else:
            out[k] = a
        singular = (bad_a <= pa) | (bad_b <= pb)
        if singular.any():
            out[k, singular] = np.nan
    return out
