"""k-nearest-neighbour DTW search over many templates, with lower bounds and early abandoning.

Templates of any lengths are packed once (:func:`build_templates`). A query is ranked against
them by ū = 2u/(P+Q) (default; comparable across template lengths) or by u. The search

1. computes for every template a lower bound of u: an endpoint (LB_Kim-style) bound in O(C),
   w₀ d(0,0) + d(P−1,Q−1), and — when the DTW band is wide enough for it to pay off
   (``bounds="auto"``) — in O((P+Q)·C) an LB_Keogh-style bound with
   the Sakoe–Chiba envelope of the template over each query row *and* of the query over each
   template column (full-range boxes without a window). For symmetric2 the two add up (each
   row and each column is entered once along any path, at a cost no smaller than its bound; the
   entry weights sum to the path's P+Q); for symmetric1 the larger one is used. Channels with a
   NaN inside an envelope contribute nothing, which keeps the bound valid under the kernel's NaN
   renormalisation (:mod:`signature.matching.dtw`);
2. visits templates in increasing bound order, stops as soon as a bound exceeds the current
   k-th best, and runs the DTW with early abandoning: a template is dropped at the first row
   whose smallest accumulated cost — plus, when the envelope bound is in use, the row bounds of
   all rows still to come (the UCR-suite cumulative bound) — reaches the k-th best.

The result is exact: the same neighbours and distances as running :func:`signature.matching.dtw.dtw`
against every template. Subsequence (open-end) search is not supported.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from trajsig.signature.errors import InputError
from trajsig.signature.lazy_jit import lazy_jit
from trajsig.signature.matching.dtw import as_sequence, channel_weights, step_metric_codes
from trajsig.signature.matching.dtw_kernels import band_nb, cell_cost, dtw_kernel

RANKS = ("ubar", "u")


@dataclass(frozen=True, eq=False)
class TemplateSet:
    """Packed templates: ``data[offsets[k]:offsets[k+1]]`` is template k ((M_k, C) float64).

    Attributes:
        data: (Σ M_k, C) float64, read-only.
        offsets: (K+1,) int64.
        labels: optional label per template.
    """

    data: np.ndarray
    offsets: np.ndarray
    labels: tuple[str, ...] | None = None
    _buf: np.ndarray | None = field(default=None, repr=False)  # writeable owner of ``data``
    _envelopes: dict = field(default_factory=dict, repr=False, compare=False)
    """Template envelopes per (query length, window) (:func:`template_envelopes`), at most
    :data:`ENVELOPE_CACHE` entries."""

    @property
    def buffer(self) -> np.ndarray:
        """The packed data as the (writeable-typed) array handed to the compiled kernels."""
        return self.data if self._buf is None else self._buf

    def __len__(self) -> int:
        return int(self.offsets.shape[0] - 1)

    @property
    def n_channels(self) -> int:
        return int(self.data.shape[1])

    def template(self, k: int) -> np.ndarray:
        """Template k, (M_k, C)."""
        return self.data[self.offsets[k]:self.offsets[k + 1]]


def build_templates(sequences: Sequence[np.ndarray], labels: Sequence[str] | None = None) -> TemplateSet:
    """Validate and pack (M_k, C) feature arrays (e.g. ``signature_features`` of each template)."""
    if len(sequences) == 0:
        raise InputError("no templates given")
    seqs = [as_sequence(s, f"template {k}") for k, s in enumerate(sequences)]
    c_n = seqs[0].shape[1]
    for k, s in enumerate(seqs):
        if s.shape[1] != c_n:
            raise InputError(f"template {k} has {s.shape[1]} channels, template 0 has {c_n}")
    if labels is not None and len(labels) != len(seqs):
        raise InputError(f"{len(labels)} labels for {len(seqs)} templates")
    offsets = np.zeros(len(seqs) + 1, np.int64)
    np.cumsum([s.shape[0] for s in seqs], out=offsets[1:])
    buf = np.ascontiguousarray(np.concatenate(seqs, axis=0))
    data = buf.view()
    data.setflags(write=False)
    return TemplateSet(data, offsets, None if labels is None else tuple(str(x) for x in labels), buf)


@dataclass(frozen=True, eq=False)
class SearchResult:
    """k nearest templates, best first.

    Attributes:
        indices: (k,) int64 template indices.
        distances: (k,) the ranking distance (ū or u).
        u: (k,) accumulated DTW cost u of each.
        labels: their labels, or None.
        n_templates: templates searched; n_lb_pruned: skipped by the lower bound;
        n_abandoned: DTW runs ended early; n_full: DTW runs completed.
    """

    indices: np.ndarray
    distances: np.ndarray
    u: np.ndarray
    labels: tuple[str, ...] | None
    n_templates: int
    n_lb_pruned: int
    n_abandoned: int
    n_full: int


@lazy_jit(min_size=0, cache=True, nogil=True)
def _env_bound(q, t, lo, hi, w, metric, env_lo, env_hi, nan_pref, dq_min, dq_max, row_lb):  # pragma: no cover
    """Σ_i over rows of q of the cost from q_i to the envelope of t over columns lo[i]..hi[i]
    (:func:`_envelope`, then :func:`_box_cost`).

    ``env_lo``, ``env_hi`` (≥P, C), ``nan_pref`` (≥Q+1), ``dq_min``, ``dq_max`` (≥Q) are scratch;
    ``row_lb`` (≥P) receives the bound of each row. Channels with a NaN in the window (or in
    q_i) cost nothing.
    """
    p_n = q.shape[0]
    _envelope(t, lo[:p_n], hi[:p_n], env_lo, env_hi, nan_pref, dq_min, dq_max)
    return _box_cost(q, env_lo, env_hi, w, metric, row_lb)


@lazy_jit(min_size=0, cache=True)
def _transpose_band(lo, hi, q_n, ilo, ihi):  # pragma: no cover - compiled
    """Row range [ilo[j], ihi[j]] of each column j of a monotone band."""
    p_n = lo.shape[0]
    a = 0
    b = 0
    for j in range(q_n):
        while hi[a] < j:
            a += 1
        while b + 1 < p_n and lo[b + 1] <= j:
            b += 1
        ilo[j] = a
        ihi[j] = b


@lazy_jit(min_size=0, cache=True, nogil=True)
def _endpoint_bounds(q, data, offsets, w, metric, sym2):  # pragma: no cover - compiled
    """LB_Kim-style bound: w₀ d(0, 0) + d(P−1, Q−1), both cells being on every path."""
    n_t = offsets.shape[0] - 1
    p_n = q.shape[0]
    wsum = 0.0
    for c in range(w.shape[0]):
        wsum += w[c]
    wd = 2.0 if sym2 else 1.0
    out = np.empty(n_t)
    for k in range(n_t):
        tt = data[offsets[k]:offsets[k + 1]].T  # (C, Q) view: cell_cost reads tt[c, j]
        q_n = tt.shape[1]
        v = wd * cell_cost(q, 0, tt, 0, w, wsum, metric)
        if p_n > 1 or q_n > 1:
            v += cell_cost(q, p_n - 1, tt, q_n - 1, w, wsum, metric)
        out[k] = v
    return out


@lazy_jit(min_size=0, cache=True, nogil=True)
def _envelope(t, lo, hi, env_lo, env_hi, nan_pref, dq_min, dq_max):  # pragma: no cover - compiled
    """``env_lo[i, c]``, ``env_hi[i, c]``: min and max of ``t[lo[i]..hi[i], c]`` for i < len(lo)
    (monotone deques, O(len(t) + len(lo)) per channel), or (−inf, +inf) where that window holds
    a NaN — a box that costs nothing, as the NaN-renormalised DTW cost requires.

    ``nan_pref`` (≥ len(t)+1), ``dq_min``, ``dq_max`` (≥ len(t)) are scratch.
    """
    p_n = lo.shape[0]
    q_n, c_n = t.shape
    nan_pref[0] = 0
    for c in range(c_n):
        for j in range(q_n):
            nan_pref[j + 1] = nan_pref[j] + (1 if math.isnan(t[j, c]) else 0)
        h0 = 0
        t0 = 0
        h1 = 0
        t1 = 0
        nxt = 0
        for i in range(p_n):
            while nxt <= hi[i]:
                v = t[nxt, c]
                if not math.isnan(v):
                    while t0 > h0 and t[dq_min[t0 - 1], c] >= v:
                        t0 -= 1
                    dq_min[t0] = nxt
                    t0 += 1
                    while t1 > h1 and t[dq_max[t1 - 1], c] <= v:
                        t1 -= 1
                    dq_max[t1] = nxt
                    t1 += 1
                nxt += 1
            while h0 < t0 and dq_min[h0] < lo[i]:
                h0 += 1
            while h1 < t1 and dq_max[h1] < lo[i]:
                h1 += 1
            if nan_pref[hi[i] + 1] - nan_pref[lo[i]] > 0 or h0 >= t0:
                env_lo[i, c] = -np.inf
                env_hi[i, c] = np.inf
            else:
                env_lo[i, c] = t[dq_min[h0], c]
                env_hi[i, c] = t[dq_max[h1], c]


@lazy_jit(min_size=0, cache=True, nogil=True)
def _box_cost(x, env_lo, env_hi, w, metric, row_cost):  # pragma: no cover - compiled
    """Σ_i of the cost from x_i to the box [env_lo[i], env_hi[i]] (channels where x_i is NaN or
    the box is unbounded cost 0); ``row_cost`` (≥P) receives each row's term."""
    p_n, c_n = x.shape
    total = 0.0
    for i in range(p_n):
        acc = 0.0
        for c in range(c_n):
            v = x[i, c]
            d = 0.0
            if v < env_lo[i, c]:
                d = env_lo[i, c] - v
            elif v > env_hi[i, c]:
                d = v - env_hi[i, c]
            acc += w[c] * (d if metric == 1 else d * d)
        v = math.sqrt(acc) if metric == 0 else acc
        row_cost[i] = v
        total += v
    return total


@lazy_jit(min_size=0, cache=True, nogil=True)
def template_envelopes(data, offsets, p_n, r):  # pragma: no cover - compiled
    """Envelopes of every template over the Sakoe–Chiba band rows of a query of ``p_n`` samples:
    (lo, hi), each (K·p_n, C), rows k·p_n … (k+1)·p_n − 1 for template k (:func:`_envelope`)."""
    n_t = offsets.shape[0] - 1
    c_n = data.shape[1]
    m = 1
    for k in range(n_t):
        m = max(m, offsets[k + 1] - offsets[k])
    env_lo = np.empty((n_t * p_n, c_n))
    env_hi = np.empty((n_t * p_n, c_n))
    lo = np.empty(p_n, np.int64)
    hi = np.empty(p_n, np.int64)
    nan_pref = np.empty(m + 1, np.int64)
    dq_min = np.empty(m, np.int64)
    dq_max = np.empty(m, np.int64)
    for k in range(n_t):
        t = data[offsets[k]:offsets[k + 1]]
        band_nb(p_n, t.shape[0], r, lo, hi)
        _envelope(t, lo, hi, env_lo[k * p_n:(k + 1) * p_n], env_hi[k * p_n:(k + 1) * p_n], nan_pref,
                  dq_min, dq_max)
    return env_lo, env_hi


@lazy_jit(min_size=0, cache=True)
def _bound_scratch(m, c_n):  # pragma: no cover - compiled
    """Scratch of the envelope bounds for sequences of up to ``m`` samples and ``c_n`` channels:
    (row range ilo, ihi (m,) int64; envelope lo, hi (m, C); NaN prefix counts (m+1,) and the two
    deques (m,) int64; per-row costs (m,))."""
    return (np.empty(m, np.int64), np.empty(m, np.int64), np.empty((m, c_n)), np.empty((m, c_n)),
            np.empty(m + 1, np.int64), np.empty(m, np.int64), np.empty(m, np.int64), np.empty(m))


@lazy_jit(min_size=0, cache=True, nogil=True)
def _cached_bounds(q, data, offsets, w, metric, sym2, r, t_lo, t_hi):  # pragma: no cover - compiled
    """Envelope bound of u against every template (the value of :func:`_lower_bounds`) from the
    templates' precomputed envelopes ``t_lo``, ``t_hi`` (:func:`template_envelopes`); the
    query's envelope is computed once per distinct template length."""
    n_t = offsets.shape[0] - 1
    p_n, c_n = q.shape
    lens = offsets[1:] - offsets[:-1]
    m = p_n
    for k in range(n_t):
        m = max(m, lens[k])
    out = np.empty(n_t)
    lo = np.empty(p_n, np.int64)
    hi = np.empty(p_n, np.int64)
    ilo, ihi, q_lo, q_hi, nan_pref, dq_min, dq_max, row_cost = _bound_scratch(m, c_n)
    by_len = np.argsort(lens, kind="mergesort")
    last = -1
    for mm in range(n_t):
        k = by_len[mm]
        q_n = lens[k]
        if q_n != last:
            band_nb(p_n, q_n, r, lo, hi)
            _transpose_band(lo, hi, q_n, ilo, ihi)
            _envelope(q, ilo[:q_n], ihi[:q_n], q_lo, q_hi, nan_pref, dq_min, dq_max)
            last = q_n
        t = data[offsets[k]:offsets[k + 1]]
        lb_rows = _box_cost(q, t_lo[k * p_n:(k + 1) * p_n], t_hi[k * p_n:(k + 1) * p_n], w, metric,
                           row_cost)
        lb_cols = _box_cost(t, q_lo, q_hi, w, metric, row_cost)
        out[k] = lb_rows + lb_cols if sym2 else max(lb_rows, lb_cols)
    return out


def cached_envelopes(templates: TemplateSet, p_n: int, r: float) -> tuple[np.ndarray, np.ndarray]:
    """The templates' envelopes for queries of ``p_n`` samples and band half-width ``r`` (< 0: no
    band), computed once and kept on ``templates`` (the :data:`ENVELOPE_CACHE` most recent)."""
    key = (int(p_n), float(r))
    cache = templates._envelopes
    env = cache.get(key)
    if env is None:
        env = template_envelopes(templates.buffer, templates.offsets, int(p_n), float(r))
        while len(cache) >= ENVELOPE_CACHE:
            cache.pop(next(iter(cache)), None)
        cache[key] = env
    return env


ENVELOPE_CACHE = 4
"""Query lengths whose template envelopes a :class:`TemplateSet` keeps (each K·P·C·16 bytes)."""


@lazy_jit(min_size=0, cache=True)
def _lower_bounds(q, data, offsets, w, metric, sym2, r):  # pragma: no cover - compiled
    """Envelope (LB_Keogh-style, both directions) bound of u against every template, computed
    per template and query (the reference for :func:`_cached_bounds`, which the search uses)."""
    n_t = offsets.shape[0] - 1
    p_n, c_n = q.shape
    out = np.empty(n_t)
    m = p_n
    for k in range(n_t):
        m = max(m, offsets[k + 1] - offsets[k])
    lo = np.empty(p_n, np.int64)
    hi = np.empty(p_n, np.int64)
    ilo, ihi, env_lo, env_hi, nan_pref, dq_min, dq_max, row_lb = _bound_scratch(m, c_n)
    for k in range(n_t):
        t = data[offsets[k]:offsets[k + 1]]
        q_n = t.shape[0]
        band_nb(p_n, q_n, r, lo, hi)
        lb_rows = _env_bound(q, t, lo, hi, w, metric, env_lo, env_hi, nan_pref, dq_min, dq_max, row_lb)
        _transpose_band(lo, hi, q_n, ilo, ihi)
        lb_cols = _env_bound(t, q, ilo, ihi, w, metric, env_lo, env_hi, nan_pref, dq_min, dq_max,
                             row_lb)
        out[k] = lb_rows + lb_cols if sym2 else max(lb_rows, lb_cols)
    return out


BOUNDS = ("auto", "envelope", "endpoints", "none")
ENVELOPE_WORTH = 1.0
"""``bounds="auto"`` uses the envelope bound when a template's DTW band has more than this many
cells per (P+Q)·C bound operations; otherwise the O(1) endpoint bound only orders the search.
With the envelopes cached per template set the bound costs little more than its (P+Q)·C
operations, and it spares most DTW runs: 1-NN over 1000 random-walk templates with a 10 % band,
median CPU per query (interleaved runs, same neighbours): 40–90 samples 13.9 → 7.4 ms, 150–300
samples 66 → 22 ms going from 8 to 1 (the band there has 1.6–3 cells per bound operation)."""


def _bounds_for(q: np.ndarray, templates: TemplateSet, w: np.ndarray, mcode: int, sym2: bool,
                r: float, bounds: str) -> tuple[np.ndarray, bool]:
    """(lower bounds of u per template, whether the envelope bound was used)."""
    ends = _endpoint_bounds(q, templates.buffer, templates.offsets, w, mcode, sym2)
    if bounds == "endpoints":
        return ends, False
    p_n = q.shape[0]
    if bounds == "auto":
        lens = np.diff(templates.offsets)
        cells = lens * p_n if r < 0 else np.minimum(lens, 2 * r + 1) * p_n
        if np.median(cells / ((p_n + lens) * q.shape[1])) <= ENVELOPE_WORTH:
            return ends, False
    t_lo, t_hi = cached_envelopes(templates, p_n, r)
    env = _cached_bounds(q, templates.buffer, templates.offsets, w, mcode, sym2, r, t_lo, t_hi)
    return np.maximum(env, ends), True


@lazy_jit(min_size=0, cache=True, nogil=True)
def _knn_kernel(q, data, offsets, order, lbs, w, metric, sym2, r, k_best, by_ubar, use_tail,
                out_idx, out_dist, out_u):  # pragma: no cover - compiled
    """Visit templates in ``order``; keep the k best (sorted) in out_*; return counters.

    With ``use_tail`` the DTW abandons as soon as a row's minimum plus the envelope bounds of the
    rows still to come reaches the k-th best (UCR-suite style cumulative bound).
    """
    p_n, c_n = q.shape
    dummy8 = np.zeros(1, np.int8)
    dummy64 = np.zeros(1, np.int64)
    m = p_n
    for kk in range(offsets.shape[0] - 1):
        m = max(m, offsets[kk + 1] - offsets[kk])
    env_lo = np.empty((p_n, c_n))
    env_hi = np.empty((p_n, c_n))
    nan_pref = np.empty(m + 1, np.int64)
    dq_min = np.empty(m, np.int64)
    dq_max = np.empty(m, np.int64)
    row_lb = np.empty(p_n)
    tail = np.zeros(p_n + 1 if use_tail else 1)
    n_found = 0
    pruned = 0
    abandoned = 0
    full = 0
    for m in range(order.shape[0]):
        k = order[m]
        t = data[offsets[k]:offsets[k + 1]]
        q_n = t.shape[0]
        denom = 0.5 * (p_n + q_n) if by_ubar else 1.0
        worst = out_dist[k_best - 1] if n_found == k_best else np.inf
        if lbs[k] / denom > worst:
            pruned += order.shape[0] - m  # bounds are sorted: nothing later can enter
            break
        lo = np.empty(p_n, np.int64)
        hi = np.empty(p_n, np.int64)
        band_nb(p_n, q_n, r, lo, hi)
        cutoff = worst * denom
        if cutoff < np.inf:
            cutoff = cutoff * (1.0 + 1e-9) + 1e-300
            if use_tail:
                _env_bound(q, t, lo, hi, w, metric, env_lo, env_hi, nan_pref, dq_min, dq_max, row_lb)
                tail[p_n] = 0.0
                for i in range(p_n - 1, -1, -1):
                    tail[i] = tail[i + 1] + row_lb[i]
        elif use_tail:
            tail[:] = 0.0
        u, _, _, _ = dtw_kernel(q, t, w, metric, sym2, lo, hi, False, False, cutoff, False,
                                 dummy8, dummy64, False, tail)
        if u == np.inf:
            abandoned += 1
            continue
        full += 1
        dist = u / denom
        if n_found == k_best and dist >= worst:
            continue
        # insert into the sorted k-best list
        pos = n_found if n_found < k_best else k_best - 1
        while pos > 0 and out_dist[pos - 1] > dist:
            if pos < k_best:
                out_dist[pos] = out_dist[pos - 1]
                out_idx[pos] = out_idx[pos - 1]
                out_u[pos] = out_u[pos - 1]
            pos -= 1
        out_dist[pos] = dist
        out_idx[pos] = k
        out_u[pos] = u
        if n_found < k_best:
            n_found += 1
    return n_found, pruned, abandoned, full


def lower_bounds(query: np.ndarray, templates: TemplateSet, *, step: str = "symmetric2",
                 window: int | None = None, metric: str = "l2",
                 weights: np.ndarray | None = None) -> np.ndarray:
    """(K,) lower bounds of u (not ū) of ``query`` against each template: the larger of the
    envelope and endpoint bounds (module docstring)."""
    q = as_sequence(query, "query")
    sym2, mcode = step_metric_codes(step, metric)
    _check(q, templates, window)
    w = channel_weights(weights, q.shape[1])
    return _bounds_for(q, templates, w, mcode, sym2, -1.0 if window is None else float(window),
                       "envelope")[0]


def _check(q: np.ndarray, templates: TemplateSet, window: int | None) -> None:
    if q.shape[1] != templates.n_channels:
        raise InputError(f"query has {q.shape[1]} channels, templates have {templates.n_channels}")
    if window is not None and (int(window) != window or window < 0):
        raise InputError(f"window must be a non-negative integer number of samples, got {window!r}")


def knn(query: np.ndarray, templates: TemplateSet, k: int = 1, *, step: str = "symmetric2",
        window: int | None = None, metric: str = "l2", weights: np.ndarray | None = None,
        rank_by: str = "ubar", bounds: str = "auto") -> SearchResult:
    """The ``k`` templates nearest to ``query`` (P, C) by DTW.

    Args:
        query: (P, C) features (same channels as the templates).
        templates: from :func:`build_templates`.
        k: number of neighbours (≤ number of templates).
        step, window, metric, weights: as :func:`signature.matching.dtw.dtw` (window in samples of each
            template, around the rescaled diagonal).
        rank_by: ``"ubar"`` (2u/(P+Q), default) or ``"u"``.
        bounds: ``"envelope"`` (envelope + endpoint bounds), ``"endpoints"`` (O(1) endpoint
            bound only), ``"none"`` (plain DTW with early abandoning, templates in order), or
            ``"auto"`` (default: envelope when the DTW band is wide compared with the bound's
            cost — no window or a wide one — else endpoints).
    """
    q = as_sequence(query, "query")
    sym2, mcode = step_metric_codes(step, metric)
    _check(q, templates, window)
    if rank_by not in RANKS:
        raise InputError(f"rank_by must be one of {', '.join(RANKS)}, got {rank_by!r}")
    n_t = len(templates)
    if not 1 <= int(k) <= n_t:
        raise InputError(f"k must be between 1 and the number of templates ({n_t}), got {k!r}")
    k = int(k)
    w = channel_weights(weights, q.shape[1])
    r = -1.0 if window is None else float(window)
    if bounds not in BOUNDS:
        raise InputError(f"bounds must be one of {', '.join(BOUNDS)}, got {bounds!r}")
    if bounds != "none":
        lbs, use_tail = _bounds_for(q, templates, w, mcode, sym2, r, bounds)
        lens = np.diff(templates.offsets)
        key = lbs / (0.5 * (q.shape[0] + lens)) if rank_by == "ubar" else lbs
        order = np.argsort(key, kind="stable").astype(np.int64)
    else:
        lbs = np.zeros(n_t)
        use_tail = False
        order = np.arange(n_t, dtype=np.int64)
    idx = np.full(k, -1, np.int64)
    dist = np.full(k, np.inf)
    us = np.full(k, np.inf)
    n_found, pruned, abandoned, full = _knn_kernel(
        q, templates.buffer, templates.offsets, order, lbs, w, mcode, sym2, r, k, rank_by == "ubar",
        use_tail, idx, dist, us)
    if n_found < k:
        raise InputError("no finite-cost DTW alignment with enough templates (no shared finite channel)")
    labels = None if templates.labels is None else tuple(templates.labels[i] for i in idx)
    return SearchResult(indices=idx, distances=dist, u=us, labels=labels, n_templates=n_t,
                        n_lb_pruned=int(pruned), n_abandoned=int(abandoned), n_full=int(full))


def nearest(query: np.ndarray, templates: TemplateSet, **kwargs) -> tuple[int, float]:
    """(index, distance) of the single nearest template (keyword arguments as :func:`knn`)."""
    res = knn(query, templates, 1, **kwargs)
    return int(res.indices[0]), float(res.distances[0])
