"""The measured edge rule's table (:func:`window_edge.edge_sq_table`) as one compiled pass, run
once a process has spent enough time on the numpy path to pay for numba.

The numpy table is ~130 small products and gathers per call: at 200 samples ~4·10⁶
multiply-adds that cost 7–10 ms of CPU, mostly per-call overhead. The kernel here does the same
sums in scalar loops over data-independent tables (:func:`kernel_tables`): per half-width m the
orthonormal coefficients of the first window and of every window centred at the samples i ≥ m
(:func:`ortho.window_basis`), the fits of every degree 4..10 as running sums over the basis terms
(NaN above the window's degree), then each candidate's squared difference from its reference.
Values agree with the numpy path to rounding (the sums run in another order;
tests/signature/test_edge_kernel.py).

When it runs (:func:`use_compiled`): the ski-rental rule of the DTW engine
(:mod:`signature.matching.dtw_engine`). A process runs the numpy table and adds up its CPU time;
once that total reaches the one-off price of the kernel (:data:`LOAD_S` when numba's disk cache
holds it, else :data:`COMPILE_S`), it compiles (``cache=True``) or loads the kernel and uses it
from then on: at most twice the CPU of the better choice in hindsight. A single ``trajsig
describe`` never pays for numba; ``learn``/``classify``, which describe thousands of short
trajectories, switch after a few hundred (the kernel saves ~4 ms of a 200-sample call, ~0.6 ms
of a 30-sample one). ``TRAJSIG_EDGE_KERNEL=numpy`` or ``=compiled`` (or :func:`set_mode`) fixes
the choice; a forced mode does not move the auto rule's account.
"""

from __future__ import annotations

import os
import threading
from functools import lru_cache

import numpy as np
from trajsig.signature.estimation.ortho import MAX_DEGREE, window_basis
from trajsig.signature.estimation.polyfit import MAX_DERIV
from trajsig.signature.lazy_jit import lazy_jit

MODES = ("auto", "numpy", "compiled")
ENV = "TRAJSIG_EDGE_KERNEL"
LOAD_S = 1.7
"""CPU s to import numba (0.6 s) and load the kernel from its disk cache (1.0 s: numba's first
cached load), measured at load 12."""
COMPILE_S = 5.4
"""CPU s to import numba and compile the kernel from an empty cache, measured at load 12."""

_lock = threading.Lock()
_state: dict = {"mode": os.environ.get(ENV, "auto"), "spent": 0.0, "price": None}


def set_mode(mode: str) -> None:
    """Fix the implementation: ``"auto"`` (the rule above), ``"numpy"`` or ``"compiled"``."""
    if mode not in MODES:
        raise ValueError(f"edge kernel mode must be one of {', '.join(MODES)}, got {mode!r}")
    _state["mode"] = mode


def use_compiled() -> bool:
    """Whether the next :func:`window_edge.edge_sq_table` call runs the compiled kernel."""
    mode = _state["mode"]
    if mode != "auto":
        return mode == "compiled"
    with _lock:
        if _state["spent"] < LOAD_S:  # below either price: no stat calls (nor hashlib's import)
            return False
        if _state["price"] is None:  # a few stat calls, once per process
            _state["price"] = LOAD_S if edge_sq_kernel.cache_index_exists() else COMPILE_S
        return _state["spent"] >= _state["price"]


def charge(seconds: float) -> None:
    """Add the CPU s of a numpy table to the process' total."""
    with _lock:
        _state["spent"] += seconds


@lru_cache(maxsize=64)
def kernel_tables(used: tuple[int, ...], kmax: int, orders: tuple[int, ...]
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Data-independent inputs of :func:`edge_sq_kernel` for the half-widths ``used`` (U,) and
    derivative ``orders`` (J'), per sample spacing (order j ÷ m^j): ``q`` (U, L+1, 2M+1) each
    window's orthonormal basis polynomials q_l at its offsets (zero beyond its width and degree);
    ``centre`` (U, J', L+1) their derivatives at the window centre; ``rows`` (U, kmax, J', L+1)
    their derivatives at the samples i < min(m, kmax) of the first window; ``deg`` (U,) each
    window's degree L_m. L = 10, M = max(used). Cached; read-only."""
    js = np.array(orders)
    big = max(used)
    q = np.zeros((len(used), MAX_DEGREE + 1, 2 * big + 1))
    centre = np.zeros((len(used), len(orders), MAX_DEGREE + 1))
    rows = np.zeros((len(used), kmax, len(orders), MAX_DEGREE + 1))
    deg = np.zeros(len(used), dtype=np.int64)
    for s, m in enumerate(used):
        basis = window_basis(m)
        L = basis.degree
        per_m = float(m) ** js[:, None]
        deg[s] = L
        q[s, :L + 1, :2 * m + 1] = basis.q.T
        centre[s, :, :L + 1] = basis.centre[js] / per_m
        r = min(m, kmax)
        rows[s, :r, :, :L + 1] = basis.rows[:r][:, js] / per_m[None]
    out = (q, centre, rows, deg)
    for a in out:
        a.setflags(write=False)
    return out


@lazy_jit(cache=True, error_model="numpy")
def edge_sq_kernel(ends, kmax, used, q, centre, rows, deg, slot_m, slot_r, p, ok):  # pragma: no cover
    """(K, J', kmax) :func:`window_edge.edge_sq_table` from :func:`kernel_tables`: ``ends``
    (n, d); ``used`` (U,) half-widths; per candidate the slot in ``used`` of its window
    ``slot_m`` and of its reference ``slot_r`` (K,), its degree ``p`` and ``ok`` (p + 2 ≤ 10)."""
    n, d = ends.shape
    cols = np.ascontiguousarray(ends.T)  # (d, n): each window's column contiguous
    nu = used.shape[0]
    nj = centre.shape[1]
    fits = np.empty((nu, MAX_DEGREE - MAX_DERIV + 1, nj, kmax, d))  # degrees 4..10
    coef = np.empty((q.shape[1], d))
    for s in range(nu):
        m = used[s]
        r = min(m, kmax)
        L = deg[s]
        for i in range(kmax):
            if i == 0 or i >= r:  # the first window's coefficients, then each centred window's
                start = 0 if i < r else i - m
                top = min(2 * m + 1, n - start)  # rows past the end meet zero filter taps
                for ll in range(L + 1):
                    for c in range(d):  # four running sums (short dependency chains)
                        a0 = a1 = a2 = a3 = 0.0
                        o = 0
                        while o + 4 <= top:
                            a0 += q[s, ll, o] * cols[c, start + o]
                            a1 += q[s, ll, o + 1] * cols[c, start + o + 1]
                            a2 += q[s, ll, o + 2] * cols[c, start + o + 2]
                            a3 += q[s, ll, o + 3] * cols[c, start + o + 3]
                            o += 4
                        while o < top:
                            a0 += q[s, ll, o] * cols[c, start + o]
                            o += 1
                        coef[ll, c] = (a0 + a1) + (a2 + a3)
            wts = rows[s, i] if i < r else centre[s]
            for j in range(nj):
                for c in range(d):
                    acc = 0.0
                    for ll in range(L + 1):
                        acc += wts[j, ll] * coef[ll, c]
                        if ll >= MAX_DERIV:  # degree ll = 4..10
                            fits[s, ll - MAX_DERIV, j, i, c] = acc
                    for ll in range(max(L + 1, MAX_DERIV), MAX_DEGREE + 1):
                        fits[s, ll - MAX_DERIV, j, i, c] = np.nan
    k = slot_m.shape[0]
    out = np.empty((k, nj, kmax))
    for a in range(k):
        pa = p[a] - MAX_DERIV
        pr = min(pa + 2, MAX_DEGREE - MAX_DERIV)
        for j in range(nj):
            for i in range(kmax):
                if not ok[a]:
                    out[a, j, i] = np.nan
                    continue
                acc = 0.0
                for c in range(d):
                    diff = fits[slot_m[a], pa, j, i, c] - fits[slot_r[a], pr, j, i, c]
                    acc += diff * diff
                out[a, j, i] = acc
    return out
