"""Local least-squares polynomial fits against non-uniform times, batched over samples.

For sample i with window centre c (2m+1 samples) the times are mapped to u = (t − t_c)/h on
[−1, 1] (h the larger distance from t_c to the window's ends). The window's discrete
orthonormal polynomials q_0..q_p (orthonormal over its 2m+1 samples) come from the Stieltjes
three-term recurrence, O(p·m) per window instead of the O(p²·m) of normal equations; the fit of
degree p is then Σ_l (q_l·x) q_l, and its j-th derivative at u₀ = (t_i − t_c)/h is
Σ_l (q_l·x) q_l^{(j)}(u₀) / h^j, the rows q_l^{(j)}(u₀) following the differentiated recurrence.

Every step is one numpy operation over a block of samples: arrays are laid out (p+1, …, B) with
the samples last, looping only over the p+1 basis indices. The batched ``np.linalg.solve``
versions (``polyfit.fit_at_reference``, ``linear_weights.fit_weights_at_reference``) are the
tests' reference; results agree to rounding (tests/signature/test_local_fit.py).
"""

from __future__ import annotations

import numpy as np
from trajsig.signature.estimation import local_fit_cross as cross_moments
from trajsig.signature.estimation import local_fit_kernels as kernels
from trajsig.signature.estimation import local_fit_lanes as lanes
from trajsig.signature.estimation.local_fit_kernels import runs_compiled
from trajsig.signature.estimation.weight_store import ORDERS, FitEntry, FitMoments, WeightStore, active_store

_BLOCK = 2048
"""Samples per block: the (p+1, 2m+1, block) basis of a block stays in the 2 MB L2 cache for
the usual windows (memory ∝ block × window × degree)."""


def _compiled(centres: np.ndarray, m: int, p: int) -> bool:
    """Whether a call over the windows centred at ``centres`` runs the compiled kernels
    (:func:`~.local_fit_kernels.runs_compiled`)."""
    return runs_compiled(centres.size, m, p)


def _window_times(t: np.ndarray, centres: np.ndarray, at: np.ndarray,
                  m: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """u (2m+1, B) = (t − t_c)/h at the windows' samples, u₀ (B,) at ``at``, h (B,) (s): the
    larger distance from the centre's time to its window's ends."""
    idx = centres[None, :] + np.arange(-m, m + 1)[:, None]  # (w, B)
    tc = t[centres]
    h = np.maximum(t[centres + m] - tc, tc - t[centres - m])
    with np.errstate(divide="ignore", invalid="ignore"):  # h = 0: a singular window, NaN
        return (t[idx] - tc) / h, (t[at] - tc) / h, h


def _recur(u: np.ndarray, u0: np.ndarray, q: np.ndarray, qd: np.ndarray, a_prev: np.ndarray,
           bad: np.ndarray, first: int) -> np.ndarray:
    """Fill q[l+1] (w, B) and qd[:, l+1] (J+1, B) for l = first..len(q)−2 in place from
    q[first], q[first−1] (and their rows), a_prev (B,) the norm of q[first] before
    normalisation (unused when first = 0); marks in ``bad`` the windows whose next polynomial
    vanishes. Returns the last norm."""
    orders = np.arange(1, qd.shape[0])[:, None]
    for ell in range(first, q.shape[0] - 1):
        uq = u * q[ell]
        b_l = np.einsum("wb,wb->b", uq, q[ell])
        v = q[ell + 1]
        np.subtract(uq, b_l * q[ell], out=v)
        dv = qd[:, ell + 1]
        np.multiply(u0 - b_l, qd[:, ell], out=dv)
        dv[1:] += orders * qd[:-1, ell]  # d^j(u q) = u q^(j) + j q^(j−1)
        if ell:
            v -= a_prev * q[ell - 1]
            dv -= a_prev * qd[:, ell - 1]
        a = np.sqrt(np.einsum("wb,wb->b", v, v))
        bad |= ~(a > 0.0)
        a = np.where(a > 0.0, a, 1.0)
        v /= a
        dv /= a
        a_prev = a
    return a_prev


def _orthonormal(t: np.ndarray, centres: np.ndarray, at: np.ndarray, m: int, p: int,
                 jmax: int, tail: bool = False) -> tuple[np.ndarray, ...]:
    """The windows' discrete orthonormal polynomials: q (p+1, 2m+1, B) at the windows' samples,
    their derivatives qd (jmax+1, p+1, B) at ``at`` (d/du, divide order j by h^j), and h (B,) (s);
    with ``tail`` also the last norm a (B,) and the flags of singular windows (B,), from which
    :func:`_extend` continues the recurrence.

    Stieltjes procedure on u = (t − t_c)/h, vectorised over the windows (samples last): the
    three-term recurrence q_{l+1} = ((u − b_l) q_l − a_l q_{l−1})/a_{l+1} with b_l = Σ u q_l²
    and a_{l+1} the norm, O(p·w) per window, and the same recurrence differentiated for the
    rows at u₀. The degree-p fit is Σ_l (q_l·x) q_l, so its derivative weights are
    Σ_l q_l qd_{j,l} (no normal equations); the first p'+1 rows are those of degree p' ≤ p.
    NaN where a window has fewer than p+1 distinct times."""
    u, u0, h = _window_times(t, centres, at, m)
    w, b = u.shape
    q = np.empty((p + 1, w, b))
    qd = np.zeros((jmax + 1, p + 1, b))
    q[0] = 1.0 / np.sqrt(w)
    qd[0, 0] = 1.0 / np.sqrt(w)
    bad = np.zeros(b, dtype=bool)
    a = _recur(u, u0, q, qd, np.zeros(b), bad, 0)
    if tail:
        return q, qd, h, a, bad
    if bad.any():
        q[:, :, bad] = np.nan
        qd[:, :, bad] = np.nan
    return q, qd, h


def _coefficients(x: np.ndarray, centres: np.ndarray, q: np.ndarray, m: int) -> np.ndarray:
    """(p+1, 3, B) projections q_l·(x − x_c) on the windows' orthonormal bases of the positions
    relative to each window's centre sample (the constant is in every fit's span, so only the
    position itself changes, by x_c: far from the origin this keeps the small local variation
    from cancelling against the offset). Consecutive centres (a block of the interior) take
    their windows by slices instead of a gather: the same differences."""
    b = centres.size
    if b and centres[-1] - centres[0] + 1 == b and bool(np.all(np.diff(centres) == 1)):
        xw = np.empty((3, 2 * m + 1, b))
        c0 = int(centres[0])
        for xc, out in zip(x.T, xw, strict=True):
            row = np.ascontiguousarray(xc[c0 - m:c0 + b + m])
            for k in range(2 * m + 1):
                np.subtract(row[k:k + b], row[m:m + b], out=out[k])
    else:
        idx = centres[None, :] + np.arange(-m, m + 1)[:, None]
        xw = np.stack([xc[idx] - xc[centres] for xc in x.T])  # (3, w, B), contiguous
    return np.einsum("lwb,dwb->ldb", q, xw)


def fit_at(t: np.ndarray, x: np.ndarray, centres: np.ndarray, at: np.ndarray, m: int, p: int,
           jmax: int) -> np.ndarray:
    """(b, jmax+1, 3) derivatives (L/s^j) at samples ``at`` of the degree-p fits over the
    windows of 2m+1 samples centred at ``centres`` (NaN where a window's basis is singular).
    Inside a :func:`~signature.estimation.weight_store.shared_weights` scope of ``t`` the fits
    are w·(x − x_c) + x_c with the shared weights (the same values to rounding)."""
    store = active_store()
    if store is not None and store.serves(t, centres, at, m):
        entry = store.entry(m, p)
        if entry is not None and _compiled(centres, m, p) and not entry.have[at].any():
            if jmax >= ORDERS:
                raise ValueError(f"derivative order {jmax} above the stored orders ({ORDERS - 1})")
            fits = np.empty((at.size, ORDERS, 3))  # every sample new: weights and fits in one pass
            _fill(store, entry, at, m, p, x, fits)
            return fits[:, :jmax + 1]
        w = _stored(store, at, m, p, tuple(range(jmax + 1)))
        if w is not None:
            return _apply(w, x, centres, m)
    b = centres.size
    if _compiled(centres, m, p):
        out = np.empty((1, b, jmax + 1, 3))
        kernels.fits_kernel.compiled()(t, x, centres, at, m, p, jmax, p, out)
        return out[0]
    out = np.empty((b, jmax + 1, 3))
    scale = np.arange(jmax + 1)[:, None, None]
    for s in range(0, b, _BLOCK):
        cb, ab = centres[s:s + _BLOCK], at[s:s + _BLOCK]
        q, qd, h = _orthonormal(t, cb, ab, m, p, jmax)
        res = np.einsum("jlb,ldb->jdb", qd, _coefficients(x, cb, q, m)) / h[None, None, :] ** scale
        res[0] += x[cb].T
        out[s:s + _BLOCK] = res.transpose(2, 0, 1)
    return out


def _apply(w: np.ndarray, x: np.ndarray, centres: np.ndarray, m: int) -> np.ndarray:
    """(b, J, 3) fits w·(x − x_c) + x_c (order 0 only) of the weights w (b, J, 2m+1) of the
    windows centred at ``centres``, in blocks."""
    b = centres.size
    out = np.empty((b, w.shape[1], 3))
    if _compiled(centres, m, 0):
        kernels.apply_kernel.compiled()(x, centres, m, w, out)
        return out
    offsets = np.arange(-m, m + 1)[None, :]
    for s in range(0, b, _BLOCK):
        cb = centres[s:s + _BLOCK]
        xc = x[cb]
        xw = x[cb[:, None] + offsets] - xc[:, None, :]  # (B, 2m+1, 3)
        res = np.matmul(w[s:s + _BLOCK], xw)
        res[:, 0] += xc
        out[s:s + _BLOCK] = res
    return out


KEPT_EXTRA = 2
"""Degrees the compiled fit pass runs past a half-width's highest column degree inside a scope
(capped at 2m, the most a window of 2m+1 samples supports), so that the bias reference's extra
terms (degree p + 2 on the same windows) are read back (:func:`reference_increment`)."""
INCREMENT_ORDERS = (2, 3)
"""Derivative orders whose bias-reference increments the fit pass keeps (the standard errors'
bias terms: κ through r″, τ through r‴); another order's are computed when asked for."""


def standard_fits(t: np.ndarray, x: np.ndarray, m: int, columns: list[tuple[int, int, int]],
                  out: np.ndarray, cross: tuple[list[cross_moments.BigKey], list[cross_moments.SmallKey]]
                  | None = None) -> bool:
    """The fits of several columns on half-width m at every sample's standard window (2m+1
    samples centred at clip(i, m, N − 1 − m)) from one recurrence per window, compiled
    (:mod:`.local_fit_lanes`): ``columns`` = ((degree, order j, destination k), ...), column k of
    ``out`` (K, 3, N) gets the order-j derivative (L/s^j) of the degree fit. ``x`` (N, 3)
    positions. Inside a :func:`~signature.estimation.weight_store.shared_weights` scope of ``t``
    the pass runs :data:`KEPT_EXTRA` degrees further and keeps, for the columns of order ≥ 1,
    what the standard errors need of these windows (:class:`~.weight_store.FitMoments`: the
    Gram matrices of every pair and the bias reference's increments) for :func:`gram_of` and
    :func:`reference_increment`, and what ``cross`` asks for (:func:`.local_fit_cross.requests`
    for this half-width: the Gram matrices of columns on windows of different half-widths,
    :func:`.local_fit_cross.cross_gram`). Returns False, with nothing written, when the call is
    below the compiled size (:data:`~.local_fit_kernels.MIN_WORK`): callers then fit by
    :func:`fit_at`."""
    n = t.shape[0]
    p = max(deg for deg, _, _ in columns)
    if not runs_compiled(n, m, p):
        return False
    store = active_store()
    kept = None
    in_scope = store is not None and store.t is t
    if in_scope:
        cols = tuple(sorted({(int(deg), int(j)) for deg, j, _ in columns if j >= 1}))
        if cols:
            kept = store.fit_moments(m, max(p, min(p + KEPT_EXTRA, 2 * m)), cols, KEPT_EXTRA, x,
                                     INCREMENT_ORDERS)
    top = p if kept is None else kept.p
    big, small = cross if cross is not None and in_scope else ([], [])
    if small:  # the smaller side needs the basis one degree past its columns
        top = max(top, max(deg for _, deg, _ in small) + 1)
    degs, js, dest = (np.array(c, dtype=np.int64) for c in zip(*columns, strict=True))
    none = np.empty((0, 0, 0))
    empty = np.empty(0, dtype=np.int64)
    xt = np.ascontiguousarray(x.T)  # coordinate rows: the kernel reads windows across lanes
    xl, xs, xgram, xlc, xse, hinv = cross_moments.kernel_arrays(m, big, small, n if big or small else 0)
    if kept is None:
        bad = np.empty(n if big or small else 0, dtype=np.int64)
        lanes.lane_fits_kernel.compiled()(t, xt, np.arange(n), m, top, degs, js, dest, out, none,
                                          bad, empty, empty, empty, empty, 0, empty,
                                          np.empty((0, 0)), none, np.empty((0, 0)),
                                          xl, xs, xgram, xlc, xse, hinv)
        if big or small:
            cross_moments.keep(t, m, big, small, xgram, xlc, xse, hinv, bad)
        return True
    mdeg, mj = (np.array(c, dtype=np.int64) for c in zip(*kept.cols, strict=True))
    pa, pb = (np.array(c, dtype=np.int64) for c in zip(*kept.pairs, strict=True))
    inc = np.array([kept.cols.index(c) for c in kept.inc], dtype=np.int64)
    lanes.lane_fits_kernel.compiled()(t, xt, np.arange(n), m, top, degs, js, dest, out, none,
                                      kept.bad, mdeg, mj, pa, pb, kept.extra, inc, kept.gram,
                                      kept.diff if inc.size else none,
                                      kept.gain2 if inc.size else np.empty((0, 0)),
                                      xl, xs, xgram, xlc, xse, hinv)
    kept.have[:] = True
    if big or small:
        cross_moments.keep(t, m, big, small, xgram, xlc, xse, hinv, kept.bad)
    return True


def _kept(t: np.ndarray, at: np.ndarray, m: int) -> FitMoments | None:
    """The scope's :class:`~.weight_store.FitMoments` of half-width m covering ``at``, or None."""
    store = active_store()
    kept = store.existing_moments(m) if store is not None and store.t is t else None
    return kept if kept is not None and kept.have[_rows_of(at)].all() else None


def gram_of(t: np.ndarray, at: np.ndarray, m: int, pairs: list[tuple[tuple[int, int], tuple[int, int]]],
            p_mask: int) -> np.ndarray | None:
    """(len(pairs), b) ⟨W_a, W_b⟩ (1/s^(j_a + j_b)) at the samples ``at`` of the pairs of
    columns (a, b), each (degree, order ≥ 1), on the standard windows of half-width m, read back
    from the scope's :class:`~.weight_store.FitMoments` in one gather (NaN where a window has
    fewer than ``p_mask`` + 1 distinct times, as :func:`derivative_rows` of degree ``p_mask``);
    None when the pass did not keep every pair (then from :func:`derivative_rows`)."""
    kept = _kept(t, at, m) if pairs else None
    if kept is None:
        return None
    idx = [kept.pair(a, b) for a, b in pairs]
    if any(i is None for i in idx):
        return None
    ix = _rows_of(at)
    g = kept.gram[:, ix][idx] if isinstance(ix, np.ndarray) else kept.gram[idx, ix]
    singular = kept.bad[ix] <= p_mask
    if singular.any():
        g[:, singular] = np.nan
    return g


def derivative_rows(t: np.ndarray, at: np.ndarray, m: int, p: int) -> np.ndarray:
    """(ORDERS, p+1, b) scaled derivative rows q_l^{(j)}(u₀)/h^j (1/s^j) at the samples ``at``
    of the orthonormal bases of their standard windows (2m+1 samples centred at
    clip(at, m, N − 1 − m)): the order-j weights of the degree-p' fit (p' ≤ p) on such a window
    are Σ_{l ≤ p'} rows[j, l] q_l, so two fits of degrees p_a, p_b on the same window have
    ⟨W_a, W_b⟩ = Σ_{l ≤ min(p_a, p_b)} rows[j_a, l] rows[j_b, l] (the basis is orthonormal;
    :func:`gram_of` reads such sums back where :func:`standard_fits` kept them). NaN where a
    window has fewer than p + 1 distinct times."""
    t = np.ascontiguousarray(t, dtype=np.float64)
    at = np.ascontiguousarray(at, dtype=np.int64)
    n = t.shape[0]
    out = np.empty((ORDERS, p + 1, at.size))
    if runs_compiled(at.size, m, p):
        empty = np.empty(0, dtype=np.int64)
        bad = np.empty(at.size, dtype=np.int64)
        none = np.empty((0, 0, 0))
        lanes.lane_fits_kernel.compiled()(t, np.empty((3, 0)), at, m, p, empty, empty, empty, none,
                                          out, bad, empty, empty, empty, empty, 0, empty,
                                          np.empty((0, 0)), none, np.empty((0, 0)),
                                          *cross_moments.kernel_arrays(m, [], [], 0))
        out[:, :, bad <= p] = np.nan
        return out
    scale = np.arange(ORDERS)[:, None, None]
    centres = np.clip(at, m, n - 1 - m)
    for s in range(0, at.size, _BLOCK):
        _, qd, h = _orthonormal(t, centres[s:s + _BLOCK], at[s:s + _BLOCK], m, p, ORDERS - 1)
        out[:, :, s:s + _BLOCK] = qd / h ** scale
    return out


def fits_by_degree(t: np.ndarray, x: np.ndarray, centres: np.ndarray, m: int, p: int,
                   jmax: int, compiled: bool = False) -> np.ndarray:
    """(p+1, b, jmax+1, 3): row p' holds the derivatives (L/s^j) at the ``centres`` of the
    degree-p' fits over their 2m+1-sample windows, for every p' ≤ p at once (the bases are
    nested, so each degree adds one term of the same projection: one recurrence per window
    serves every degree, like :mod:`signature.estimation.ortho` for uniform times). Compiled
    from the call's own size (:func:`~.local_fit_kernels.runs_compiled`), or when ``compiled``
    (a task's choice, :func:`~.local_fit_kernels.compile_for`)."""
    b = centres.size
    out = np.empty((p + 1, b, jmax + 1, 3))
    if (compiled and kernels.ENABLED) or _compiled(centres, m, p):
        kernels.fits_kernel.compiled()(t, x, centres, centres, m, p, jmax, 0, out)
        return out
    scale = np.arange(jmax + 1)[None, :, None, None]
    for s in range(0, b, _BLOCK):
        cb = centres[s:s + _BLOCK]
        q, qd, h = _orthonormal(t, cb, cb, m, p, jmax)
        terms = np.einsum("jlb,ldb->ljdb", qd, _coefficients(x, cb, q, m)) / h ** scale
        terms[0, 0] += x[cb].T
        out[:, s:s + _BLOCK] = np.cumsum(terms, axis=0).transpose(0, 3, 1, 2)
    return out


def fit_weights(t: np.ndarray, centres: np.ndarray, at: np.ndarray, m: int, p: int,
                js: tuple[int, ...]) -> np.ndarray:
    """(b, len(js), 2m+1) weights (1/s^j) of the derivatives ``js`` at ``at`` of the degree-p
    fits over the windows centred at ``centres``: Σ_l qd_{j,l} q_l with the windows'
    orthonormal polynomials (:func:`_orthonormal`; NaN where a window's basis is singular).
    Inside a :func:`~signature.estimation.weight_store.shared_weights` scope of ``t`` they are
    computed once per sample and fit and read back on later calls."""
    store = active_store()
    if store is not None and store.serves(t, centres, at, m):
        w = _stored(store, at, m, p, js)
        if w is not None:
            # callers own what they get: never a view of the store's rows
            return w.copy() if np.may_share_memory(w, store.entry(m, p).rows) else w
    return _weights(t, centres, at, m, p, js)


def _weights(t: np.ndarray, centres: np.ndarray, at: np.ndarray, m: int, p: int,
             js: tuple[int, ...]) -> np.ndarray:
    """:func:`fit_weights` computed (no store)."""
    b = centres.size
    js_a = np.asarray(js, dtype=np.int64)
    out = np.empty((b, js_a.size, 2 * m + 1))
    if _compiled(centres, m, p):
        kernels.weights_kernel.compiled()(t, centres, at, m, p, js_a, out)
        return out
    for s in range(0, b, _BLOCK):
        cb, ab = centres[s:s + _BLOCK], at[s:s + _BLOCK]
        q, qd, h = _orthonormal(t, cb, ab, m, p, int(js_a.max()))
        rows = qd[js_a] / h[None, None, :] ** js_a[:, None, None]  # (len(js), p+1, B)
        out[s:s + _BLOCK] = np.einsum("lwb,jlb->jwb", q, rows).transpose(2, 0, 1)
    return out


def _rows_of(at: np.ndarray) -> slice | np.ndarray:
    """An index for the samples ``at``: a slice when they are consecutive (views and block copies
    instead of gathers), else ``at``."""
    if at.size and at[-1] - at[0] + 1 == at.size and bool(np.all(np.diff(at) == 1)):
        return slice(int(at[0]), int(at[-1]) + 1)
    return at


def _stored(store: WeightStore, at: np.ndarray, m: int, p: int, js: tuple[int, ...]) -> np.ndarray | None:
    """(b, len(js), 2m+1) weights of the fit (m, p) at ``at`` from the scope's store, computing
    the samples it lacks (every order; continuing a lower degree's recurrence where its tail is
    stored); None when the fit is over the store's budget."""
    entry = store.entry(m, p)
    if entry is None:
        return None
    missing = at[~entry.have[at]]  # a repeated sample is computed twice, to the same values
    if missing.size:
        _fill(store, entry, missing, m, p)
    rows = entry.rows[_rows_of(at)]
    return rows if js == tuple(range(ORDERS)) else rows[:, list(js)]


def _fill(store: WeightStore, entry: FitEntry, missing: np.ndarray, m: int, p: int,
          x: np.ndarray | None = None, fits: np.ndarray | None = None) -> None:
    """Compute every order's weights of the fit (m, p) at the samples ``missing`` into
    ``entry`` (the store's entry of that fit), with the recurrence's tails, continuing a lower
    degree's recurrence where its tail is stored. With ``fits`` (b, ORDERS, 3) (compiled path
    only) also the fits of the positions ``x`` from those weights, in the same pass."""
    t = store.t
    centres = np.clip(missing, m, t.shape[0] - 1 - m)
    source = store.tail_source(m, p, missing)
    compiled = _compiled(centres, m, p)
    if fits is not None and not compiled:  # the caller decided on the compiled path
        raise RuntimeError("local_fit._fill: fused fits need the compiled kernels")
    if compiled:  # straight into the store's arrays
        p0, src = source if source is not None else (-1, entry)
        kernels.rows_kernel.compiled()(t, centres, missing, m, p, entry.rows, entry.tail_q,
                                       entry.tail_qd, entry.tail_a, entry.tail_bad, p0, src.rows,
                                       src.tail_q, src.tail_qd, src.tail_a, src.tail_bad,
                                       np.empty((0, 3)) if x is None else x,
                                       np.empty((0, ORDERS, 3)) if fits is None else fits)
        entry.has_tail[missing] = True
    else:
        kept = _numpy_moments(store, m, p) if source is None else None
        for s in range(0, missing.size, _BLOCK):
            sl = missing[s:s + _BLOCK]
            _weights_block(t, centres[s:s + _BLOCK], sl, m, p, entry, source, kept)
        if kept is not None:
            kept.have[missing] = True
    entry.have[missing] = True


def _numpy_moments(store: WeightStore, m: int, p: int) -> FitMoments | None:
    """The scope's :class:`~.weight_store.FitMoments` of half-width m that the numpy fit (m, p)
    fills with the Gram matrices of its orders 1..4 (no increments): the one it made before, or
    a new one where the half-width has none (a compiled pass's moments are never replaced)."""
    cols = tuple((p, j) for j in range(1, ORDERS))
    kept = store.existing_moments(m)
    if kept is not None:
        return kept if kept.cols == cols and kept.p == p and not kept.inc and not kept.extra else None
    return store.fit_moments(m, p, cols, 0, np.empty((0, 3)), ())


def _weights_block(t: np.ndarray, centres: np.ndarray, at: np.ndarray, m: int, p: int,
                   entry: FitEntry, source: tuple[int, FitEntry] | None,
                   kept: FitMoments | None = None) -> None:
    """Every order's weights of the fit (m, p) at ``at`` into ``entry``, with its tail: by the
    whole recurrence, or from the tail of the lower-degree fit ``source`` = (p₀, entry) on the
    same windows (weights of degree p₀ plus the terms p₀+1..p). With ``kept`` (whole recurrence
    only) also the Gram matrices of the orders 1..4, Σ_l R_{j_a,l} R_{j_b,l} from the scaled
    derivative rows (:func:`gram_of` reads them; the basis is orthonormal), and the singular
    windows (``bad`` 0)."""
    scale = np.arange(ORDERS)[:, None, None]
    ix = _rows_of(at)
    if source is None:
        q, qd, h, a, bad = _orthonormal(t, centres, at, m, p, ORDERS - 1, tail=True)
        new = slice(0, None)
    else:
        p0, src = source
        u, u0, h = _window_times(t, centres, at, m)
        q = np.empty((p - p0 + 2, 2 * m + 1, at.size))
        q[:2] = src.tail_q[ix].transpose(1, 2, 0)
        qd = np.zeros((ORDERS, p - p0 + 2, at.size))
        qd[:, :2] = src.tail_qd[ix].transpose(1, 2, 0)
        bad = src.tail_bad[ix].copy()
        a = _recur(u, u0, q, qd, src.tail_a[ix], bad, 1)
        new = slice(2, None)
    scaled = qd[:, new] / h[None, None, :] ** scale  # (ORDERS, p+1, b) R_{j,l}
    rows = np.einsum("lwb,jlb->bjw", q[new], scaled)  # no out=: 10× slower
    if kept is not None and source is None:
        g = np.einsum("alb,clb->acb", scaled[1:], scaled[1:])  # (4, 4, b)
        kept.gram[:, ix] = g[tuple(np.array(kept.pairs).T)]
        kept.bad[ix] = np.where(bad, 0, t.shape[0] + 1)
    if source is not None:
        rows += source[1].rows[ix]
    if bad.any():
        rows[bad] = np.nan
    entry.rows[ix] = rows
    entry.tail_q[ix] = q[-2:].transpose(2, 0, 1)
    entry.tail_qd[ix] = qd[:, -2:].transpose(2, 0, 1)
    entry.tail_a[ix] = a
    entry.tail_bad[ix] = bad
    entry.has_tail[ix] = True


def reference_increment(t: np.ndarray, x: np.ndarray, at: np.ndarray, m: int, p: int, extra: int,
                        js: tuple[int, ...]) -> tuple[np.ndarray, np.ndarray]:
    """What the degree-(p + extra) fits add to the degree-p fits on the same windows (2m+1
    samples centred at clip(at, m, N − 1 − m)) at the samples ``at`` (b,), for the derivative
    orders ``js``: diff (len(js), b, 3) = D_ref − D = Σ_{l=p+1}^{p+extra} (q_l·(x − x_c))
    q_l^{(j)}(u₀)/h^j (L/s^j) and gain2 (len(js), b) = ‖w_ref − w‖² = Σ_l (q_l^{(j)}(u₀)/h^j)²
    (1/s^2j; the bases are orthonormal, so no weights are built). ``x`` (N, 3) positions (any
    layout). Inside a :func:`~signature.estimation.weight_store.shared_weights` scope of ``t``
    the recurrence continues from the stored tail of the fit (m, p) (``extra`` steps instead of
    p + extra); NaN where a window's basis is singular."""
    t = np.ascontiguousarray(t, dtype=np.float64)
    at = np.ascontiguousarray(at, dtype=np.int64)
    n = t.shape[0]
    centres = np.clip(at, m, n - 1 - m)
    js_a = np.asarray(js, dtype=np.int64)
    kept = _kept(t, at, m)
    if (kept is not None and extra == kept.extra and p + extra <= kept.p
            and all((p, j) in kept.inc for j in js)
            and (kept.positions is x or np.array_equal(kept.positions.T, x.T))):  # (3, N) rows
        return _kept_increment(kept, at, p, extra, js)
    store = active_store()
    entry = store.existing(m, p) if store is not None and store.serves(t, centres, at, m) else None
    diff = np.empty((js_a.size, at.size, 3))
    gain2 = np.empty((js_a.size, at.size))
    if _compiled(centres, m, p + extra):
        if entry is None:
            entry = FitEntry(0, m)  # no tails
            has_tail = np.zeros(n, dtype=bool)
        else:
            has_tail = entry.has_tail
        kernels.increment_kernel.compiled()(t, x, centres, at, m, p, extra, js_a, entry.tail_q,
                                            entry.tail_qd, entry.tail_a, entry.tail_bad, has_tail,
                                            diff, gain2)
        return diff, gain2
    for s in range(0, at.size, _BLOCK):
        sl = slice(s, s + _BLOCK)
        _increment_block(t, x, centres[sl], at[sl], m, p, extra, js_a, entry, diff[:, sl], gain2[:, sl])
    return diff, gain2


def _kept_increment(kept: FitMoments, at: np.ndarray, p: int, extra: int,
                    js: tuple[int, ...]) -> tuple[np.ndarray, np.ndarray]:
    """:func:`reference_increment` read back from the increments the fit pass kept
    (:class:`~.weight_store.FitMoments`), no recurrence: read-only views of them where the
    samples are consecutive and no window is singular, else copies."""
    ix = _rows_of(at)
    cs = [kept.inc.index((p, int(j))) for j in js]
    singular = kept.bad[ix] <= p + extra
    if isinstance(ix, slice) and cs == list(range(cs[0], cs[0] + len(cs))) and not singular.any():
        # read-only views of the moments (every window regular, consecutive samples)
        diff, gain2 = kept.diff[cs[0]:cs[0] + len(cs), :, ix], kept.gain2[cs[0]:cs[0] + len(cs), ix]
        diff, gain2 = diff.view(), gain2.view()
        diff.flags.writeable = gain2.flags.writeable = False
        return diff.transpose(0, 2, 1), gain2
    # (len(js), b, 3) as a view of coordinate-major rows (the layout the bias terms read)
    diff = np.stack([kept.diff[c][:, ix] for c in cs]).transpose(0, 2, 1)
    gain2 = np.stack([kept.gain2[c, ix] for c in cs])
    if singular.any():
        diff[:, singular] = np.nan
        gain2[:, singular] = np.nan
    return diff, gain2


def _increment_block(t: np.ndarray, x: np.ndarray, centres: np.ndarray, at: np.ndarray, m: int,
                     p: int, extra: int, js: np.ndarray, entry: FitEntry | None, diff: np.ndarray,
                     gain2: np.ndarray) -> None:
    """:func:`reference_increment` of one block into ``diff``, ``gain2`` (numpy): from the
    entry's tails when it has them at every sample of the block, else by the whole recurrence."""
    if entry is not None and entry.has_tail[at].all():
        u, u0, h = _window_times(t, centres, at, m)
        q = np.empty((extra + 2, 2 * m + 1, at.size))
        q[:2] = entry.tail_q[at].transpose(1, 2, 0)
        qd = np.zeros((ORDERS, extra + 2, at.size))
        qd[:, :2] = entry.tail_qd[at].transpose(1, 2, 0)
        bad = entry.tail_bad[at].copy()
        _recur(u, u0, q, qd, entry.tail_a[at], bad, 1)
        new = slice(2, None)
    else:
        q, qd, h, _, bad = _orthonormal(t, centres, at, m, p + extra, ORDERS - 1, tail=True)
        new = slice(p + 1, None)
    rows = qd[js][:, new] / h[None, None, :] ** js[:, None, None]  # (len(js), extra, B)
    coef = _coefficients(x, centres, q[new], m)  # (extra, 3, B)
    diff[...] = np.einsum("jlb,ldb->jbd", rows, coef)
    gain2[...] = np.einsum("jlb,jlb->jb", rows, rows)
    if bad.any():
        diff[:, bad] = np.nan
        gain2[:, bad] = np.nan
