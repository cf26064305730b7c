"""Non-uniform local-fit weights computed once per scope and shared by every consumer.

With non-uniform timestamps every window has its own fit weights (one recurrence per window,
:mod:`signature.estimation.local_fit`). One ``describe()`` needs the same weights several
times: the derivative estimates (w·x), the standard errors' Gram matrices and the bias
estimates' fit and reference filters (:mod:`signature.estimation.uncertainty`). Inside
``with shared_weights(t):`` the weights of a fit (m, p) at sample i — its window centred at
clip(i, m, N − 1 − m), every derivative order 0..:data:`ORDERS` − 1 — are computed the first time
any consumer asks for them and read back afterwards; outside a scope nothing is stored.

The bias estimates' reference fit (degree p + 2 on the same window) continues the stored fit's
recurrence from its last two polynomials (:class:`FitEntry`) instead of starting over.

The store is keyed by the times array itself (``is``, not its content): a call with other
times, or with centres that are not the standard ones, computes its weights as without a
scope. Memory: about (ORDERS + 2)·(2m+1) float64 per sample and fit, allocated on first use; a
fit that would take the store past :data:`BUDGET_BYTES` is not stored (its weights are then
computed per call). This module only holds the weights; :mod:`.local_fit` computes them.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from contextvars import ContextVar

import numpy as np

ORDERS = 5
"""Derivative orders 0..4 stored per fit (every order a consumer may ask for)."""
BUDGET_BYTES = 256 * 2**20
"""Largest total size of the stored weights of one scope (bytes)."""

class FitEntry:
    """The stored weights of one fit (m, p) at the N samples, and where the numpy path computed
    them its recurrence's last state (the *tail*: q_{p−1}, q_p at the window's samples, their
    derivative rows, the last norm and the singular-window flags), from which a fit of a higher
    degree on the same windows continues instead of starting over."""

    def __init__(self, n: int, m: int) -> None:
        w = 2 * m + 1
        self.rows = np.empty((n, ORDERS, w))
        self.have = np.zeros(n, dtype=bool)
        self.tail_q = np.empty((n, 2, w))  # per sample, as the compiled kernel reads them
        self.tail_qd = np.empty((n, ORDERS, 2))
        self.tail_a = np.empty(n)
        self.tail_bad = np.zeros(n, dtype=bool)
        self.has_tail = np.zeros(n, dtype=bool)

    @staticmethod
    def nbytes(n: int, m: int) -> int:
        """Bytes of an entry of N samples and half-width m."""
        w = 2 * m + 1
        return n * 8 * (ORDERS * w + 2 * w + 2 * ORDERS + 1) + 3 * n


class FitMoments:
    """What the compiled fit pass (:func:`local_fit.standard_fits`) keeps of the standard windows
    of one half-width at the N samples (samples last), for the standard errors, instead of the
    windows' weights or basis rows: for its columns ``cols`` = ((degree, order j ≥ 1), ...) the
    Gram matrices ⟨W_a, W_b⟩ of every pair a ≤ b (``gram`` (P, N), 1/s^(j_a + j_b); pair k is
    ``pairs[k]``) and, for the bias reference of ``extra`` degrees more on the same windows, what it
    adds to each of the columns ``inc`` (those of ``cols`` the bias terms use), ``diff`` (I, 3, N)
    (L/s^j) and ``gain2`` (I, N) = ‖w_ref − w‖² (1/s^2j) (NaN where degree + extra exceeds the
    recurrence's degree ``p``); the lowest vanished degree
    per sample ``bad`` (N,) (> p: none; the moments are not NaN-masked for it), the positions
    the increments were taken of (``positions``) and which samples are filled (``have``)."""

    def __init__(self, n: int, p: int, cols: tuple[tuple[int, int], ...], extra: int,
                 positions: np.ndarray, inc: tuple[tuple[int, int], ...]) -> None:
        self.p = p
        self.cols = cols
        self.extra = extra
        self.inc = inc
        self.pairs = tuple((a, b) for a in range(len(cols)) for b in range(a, len(cols)))
        self.gram = np.empty((len(self.pairs), n))
        self.diff = np.empty((len(inc), 3, n))
        self.gain2 = np.empty((len(inc), n))
        self.bad = np.empty(n, dtype=np.int64)
        self.have = np.zeros(n, dtype=bool)
        self.positions = positions

    @staticmethod
    def nbytes(n: int, ncols: int, ninc: int) -> int:
        """Bytes of the moments of ``ncols`` columns, ``ninc`` of them with increments, at N samples."""
        return n * 8 * (ncols * (ncols + 1) // 2 + 4 * ninc + 1)

    def pair(self, a: tuple[int, int], b: tuple[int, int]) -> int | None:
        """The row of ``gram`` of the columns a, b = (degree, order), or None if one is not kept."""
        if a not in self.cols or b not in self.cols:
            return None
        ia, ib = sorted((self.cols.index(a), self.cols.index(b)))
        return self.pairs.index((ia, ib))


class WeightStore:
    """The weights of the fits against one times array ``t`` (N,), filled on demand."""

    def __init__(self, t: np.ndarray) -> None:
        self.t = t
        self.compiled = False  # marked by local_fit_kernels.compile_for: every fit of the scope compiled
        self._entries: dict[tuple[int, int], FitEntry] = {}
        self._moments: dict[int, FitMoments] = {}
        self._bytes = 0

    def serves(self, t: np.ndarray, centres: np.ndarray, at: np.ndarray, m: int) -> bool:
        """True when ``t`` is this store's times array and every window is the standard one
        (centred at clip(at, m, N − 1 − m))."""
        n = self.t.shape[0]
        return t is self.t and bool(np.array_equal(centres, np.clip(at, m, n - 1 - m)))

    def entry(self, m: int, p: int) -> FitEntry | None:
        """The entry of the fit (m, p), created empty on first use; None over the budget."""
        key = (m, p)
        if key not in self._entries:
            n = self.t.shape[0]
            size = FitEntry.nbytes(n, m)
            if self._bytes + size > BUDGET_BYTES:
                return None
            self._entries[key] = FitEntry(n, m)
            self._bytes += size
        return self._entries[key]

    def fit_moments(self, m: int, p: int, cols: tuple[tuple[int, int], ...], extra: int,
                    positions: np.ndarray, orders: tuple[int, ...]) -> FitMoments | None:
        """An empty :class:`FitMoments` of half-width m (recurrence to degree p) for the columns
        ``cols`` ((degree, order), ...), with increments for those of the derivative ``orders``,
        and the positions ``positions`` (N, 3) (replacing the half-width's earlier one); None
        over the budget."""
        old = self._moments.pop(m, None)
        n = self.t.shape[0]
        if old is not None:
            self._bytes -= FitMoments.nbytes(n, len(old.cols), len(old.inc))
        inc = tuple(c for c in cols if c[1] in orders)
        size = FitMoments.nbytes(n, len(cols), len(inc))
        if self._bytes + size > BUDGET_BYTES:
            return None
        self._moments[m] = FitMoments(n, p, cols, extra, positions, inc)
        self._bytes += size
        return self._moments[m]

    def existing_moments(self, m: int) -> FitMoments | None:
        """The :class:`FitMoments` of half-width m, or None."""
        return self._moments.get(m)

    def existing(self, m: int, p: int) -> FitEntry | None:
        """The entry of the fit (m, p) if one was created, else None (nothing allocated)."""
        return self._entries.get((m, p))

    def tail_source(self, m: int, p: int, samples: np.ndarray) -> tuple[int, FitEntry] | None:
        """(p₀, entry) of the highest degree p₀ < p on half-width m whose tails cover every one
        of ``samples``, or None."""
        best = None
        for (mm, pp), e in self._entries.items():
            if mm == m and pp < p and (best is None or pp > best[0]) and e.has_tail[samples].all():
                best = (pp, e)
        return best


_STORE: ContextVar[WeightStore | None] = ContextVar("trajsig_weight_store", default=None)


@contextmanager
def shared_weights(t: np.ndarray) -> Iterator[WeightStore]:
    """Within the block, the local-fit weights against the times ``t`` (the same array object
    the fits receive, float64 and contiguous) are computed once and shared."""
    token = _STORE.set(WeightStore(t))
    try:
        yield _STORE.get()
    finally:
        _STORE.reset(token)


def active_store() -> WeightStore | None:
    """The store of the innermost :func:`shared_weights` scope, or None."""
    return _STORE.get()
