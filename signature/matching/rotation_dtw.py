"""Rotation-aligned DTW and its exact nearest-neighbour search (docs/matching.md, "Invariance").

For a query q (P, C) and a template b (Q, C) whose first three channels are centred positions
(the rest rotation-invariant channels), the rotation-aligned distance is

    u_R(q, b) = DTW(q, R̂ b)  with  R̂ the rotation (about +z for ``yaw``, any proper rotation for
                             ``rotation``) fitted to the pairs of the warping path,

found by alternation: R₀ is fitted to the index correspondence i ↔ i (Q−1)/(P−1); then DTW with
R_k b gives a path, R_{k+1} is fitted (least squares: Kabsch; for yaw the closed-form angle
atan2(Σ b_x q_y − b_y q_x, Σ b_x q_x + b_y q_y)) to the path's pairs, until u stops decreasing;
u_R is the smallest u met. Rotating the query by S rotates every fitted R by S, so u_R is
invariant by construction (exactly, up to rounding).

Lower bound: for any rotation R, |q_i − R b_j| ≥ | |q_i| − |b_j| | (rotation), and for rotations
about z, |q_i − R b_j|² ≥ (q_iz − b_jz)² + (ρ(q_i) − ρ(b_j))² with ρ the horizontal radius. So the
DTW between the *bound profiles* (:func:`bound_profile`: positions replaced by |p| or (p_z, ρ),
invariant channels kept, same band and weights) is ≤ u_R for every R, and the envelope and
endpoint bounds of :mod:`~trajsig.signature.matching.dtw_search` on those profiles are smaller
still. The search visits templates in increasing bound order and stops when the bound passes the
k-th best: the result is the same as computing u_R against every template.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from trajsig.signature.errors import InputError
from trajsig.signature.lazy_jit import lazy_jit
from trajsig.signature.matching.dtw import as_sequence
from trajsig.signature.matching.dtw_kernels import backtrack, band_nb, dtw_kernel
from trajsig.signature.matching.dtw_search import TemplateSet, build_templates, lower_bounds

ALIGNMENTS = ("yaw", "rotation")
MAX_ITER = 8


@lazy_jit(min_size=0, cache=True)
def fit_rotation(q, b, pairs, n_pairs, yaw):  # pragma: no cover - compiled
    """(3, 3) rotation R minimising Σ |q_i − R b_j|² over the (i, j) rows of ``pairs``
    (first three channels): about +z only when ``yaw`` (closed form), else Kabsch (proper)."""
    h = np.zeros((3, 3))
    for k in range(n_pairs):
        i = pairs[k, 0]
        j = pairs[k, 1]
        for r in range(3):
            for c in range(3):
                h[r, c] += b[j, r] * q[i, c]
    out = np.eye(3)
    if yaw:
        th = np.arctan2(h[0, 1] - h[1, 0], h[0, 0] + h[1, 1])
        c = np.cos(th)
        s = np.sin(th)
        out[0, 0] = c
        out[0, 1] = -s
        out[1, 0] = s
        out[1, 1] = c
        return out
    u, _, vt = np.linalg.svd(h)
    r = vt.T @ u.T
    if np.linalg.det(r) < 0:
        vt[2, :] = -vt[2, :]
        r = vt.T @ u.T
    return r


@lazy_jit(min_size=0, cache=True, inline="always")
def _rotate_into(b, r, out):  # pragma: no cover - compiled
    for j in range(b.shape[0]):
        x, y, z = b[j, 0], b[j, 1], b[j, 2]
        out[j, 0] = r[0, 0] * x + r[0, 1] * y + r[0, 2] * z
        out[j, 1] = r[1, 0] * x + r[1, 1] * y + r[1, 2] * z
        out[j, 2] = r[2, 0] * x + r[2, 1] * y + r[2, 2] * z


@lazy_jit(min_size=0, cache=True)
def aligned_u(q, b, w, metric, sym2, lo, hi, yaw, max_iter):  # pragma: no cover - compiled
    """(u_R, iterations) of the rotation-aligned DTW (module docstring) over the band lo, hi."""
    p_n = q.shape[0]
    q_n = b.shape[0]
    pairs = np.empty((p_n, 2), np.int64)
    for i in range(p_n):
        pairs[i, 0] = i
        pairs[i, 1] = int(np.rint(i * (q_n - 1) / max(p_n - 1, 1)))
    r = fit_rotation(q, b, pairs, p_n, yaw)
    bb = b.copy()
    offs = np.zeros(p_n, np.int64)
    for i in range(1, p_n):
        offs[i] = offs[i - 1] + hi[i - 1] - lo[i - 1] + 1
    dirs = np.empty(offs[p_n - 1] + hi[p_n - 1] - lo[p_n - 1] + 1, np.int8)
    no_tail = np.zeros(1)
    best = np.inf
    it = 0
    while it < max_iter:
        _rotate_into(b, r, bb)
        u, j_end, _, _ = dtw_kernel(q, bb, w, metric, sym2, lo, hi, False, False, np.inf, True,
                                    dirs, offs, False, no_tail)
        it += 1
        if not u < best * (1.0 - 1e-12):
            best = min(best, u)
            break
        best = u
        path = backtrack(dirs, offs, lo, p_n, j_end)
        r = fit_rotation(q, b, path, path.shape[0], yaw)
    return best, it


@lazy_jit(min_size=0, cache=True, nogil=True)
def _search_kernel(q, qb, data, bdata, offsets, order, lbs, w, metric, sym2, r, yaw, max_iter,
                   by_ubar, out):  # pragma: no cover - compiled
    """1-NN over templates visited in ``order`` (increasing bound ``lbs``); out = (index, ū or u,
    u); returns (pruned, bound-DTW rejections, aligned runs)."""
    p_n = q.shape[0]
    best = np.inf
    best_u = np.inf
    best_k = -1
    no_tail = np.zeros(1)
    d8 = np.zeros(1, np.int8)
    d64 = np.zeros(1, np.int64)
    pruned = 0
    rejected = 0
    runs = 0
    for m in range(order.shape[0]):
        k = order[m]
        q_n = offsets[k + 1] - offsets[k]
        denom = 0.5 * (p_n + q_n) if by_ubar else 1.0
        if lbs[k] / denom >= best:
            pruned = order.shape[0] - m
            break
        lo = np.empty(p_n, np.int64)
        hi = np.empty(p_n, np.int64)
        band_nb(p_n, q_n, r, lo, hi)
        cutoff = best * denom
        if cutoff < np.inf:
            cutoff = cutoff * (1.0 + 1e-9) + 1e-300
        tb = bdata[offsets[k]:offsets[k + 1]]
        ub, _, _, _ = dtw_kernel(qb, tb, w, metric, sym2, lo, hi, False, False, cutoff, False,
                                 d8, d64, False, no_tail)
        if ub == np.inf:
            rejected += 1
            continue
        u, _ = aligned_u(q, data[offsets[k]:offsets[k + 1]], w, metric, sym2, lo, hi, yaw, max_iter)
        runs += 1
        if u / denom < best:
            best = u / denom
            best_u = u
            best_k = k
    out[0] = best_k
    out[1] = best
    out[2] = best_u
    return pruned, rejected, runs


def bound_profile(x: np.ndarray, alignment: str) -> np.ndarray:
    """Rotation-invariant profile of features x (M, C) whose first three channels are positions:
    |p| (``rotation``) or (p_z, √(p_x² + p_y²)) (``yaw``), followed by the other channels."""
    p = x[:, :3]
    if alignment == "rotation":
        head = np.linalg.norm(p, axis=1)[:, None]
    else:
        head = np.column_stack([p[:, 2], np.hypot(p[:, 0], p[:, 1])])
    return np.ascontiguousarray(np.column_stack([head, x[:, 3:]]))


def bound_weights(w: np.ndarray, alignment: str) -> np.ndarray:
    """Channel weights of :func:`bound_profile`: the positions' weight (equal on x, y, z for
    ``rotation``) on |p|; for ``yaw`` the weight of z on p_z and the (equal) weight of x, y on ρ."""
    head = [w[0]] if alignment == "rotation" else [w[2], w[0]]
    return np.ascontiguousarray(np.concatenate([head, w[3:]]))


@dataclass(frozen=True, eq=False)
class AlignedTemplates:
    """Templates for rotation-aligned search: packed features and their bound profiles.

    Attributes
    ----------
    features, bounds : TemplateSet
        (M_k, C) features (positions first) and (M_k, C') bound profiles, same offsets.
    alignment : str
        ``"yaw"`` or ``"rotation"``.
    """

    features: TemplateSet
    bounds: TemplateSet
    alignment: str

    def __len__(self) -> int:
        return len(self.features)


def build_aligned_templates(sequences: list[np.ndarray], labels: list[str] | None,
                            alignment: str) -> AlignedTemplates:
    """Pack (M_k, C ≥ 3) feature arrays (first three channels centred positions) for
    :func:`aligned_nearest`.

    Raises
    ------
    InputError
        Unknown alignment, fewer than 3 channels, or unequal channel counts.
    """
    if alignment not in ALIGNMENTS:
        raise InputError(f"alignment must be one of {', '.join(ALIGNMENTS)}, got {alignment!r}")
    feats = build_templates(sequences, labels)
    if feats.n_channels < 3:
        raise InputError("rotation-aligned templates need the three position channels first")
    bounds = build_templates([bound_profile(feats.template(k), alignment) for k in range(len(feats))], labels)
    return AlignedTemplates(feats, bounds, alignment)


@dataclass(frozen=True)
class AlignedMatch:
    """Nearest template under rotation-aligned DTW: index, distance (ū or u), u, label, and
    search counters (pruned by the envelope bound, rejected by the bound-profile DTW, aligned
    DTW runs)."""

    index: int
    distance: float
    u: float
    label: str | None
    n_pruned: int
    n_rejected: int
    n_aligned: int


def aligned_nearest(query: np.ndarray, templates: AlignedTemplates, *, window: int | None = None,
                    weights: np.ndarray | None = None, step: str = "symmetric2", rank_by: str = "ubar",
                    max_iter: int = MAX_ITER) -> AlignedMatch:
    """The template nearest to ``query`` (P, C) under rotation-aligned DTW (exact search).

    Parameters
    ----------
    query : ndarray, shape (P, C)
        Features, positions first (no NaN).
    templates : AlignedTemplates
    window : int or None
        Sakoe–Chiba half-width in samples of each template (None: full matrix).
    weights : ndarray, shape (C,), optional
        Channel weights; the three position channels share one weight (``yaw``: x and y share
        one, the vertical z may differ).
    step, rank_by : str
        ``"symmetric2"``/``"symmetric1"``; ``"ubar"`` (2u/(P+Q)) or ``"u"``.
    max_iter : int
        Maximum alternations of DTW and rotation fit.
    """
    from trajsig.signature.matching.dtw import channel_weights, step_metric_codes

    q = as_sequence(query, "query")
    if q.shape[1] != templates.features.n_channels:
        raise InputError(f"query has {q.shape[1]} channels, templates have {templates.features.n_channels}")
    if np.isnan(q).any():
        raise InputError("rotation-aligned matching needs finite features")
    w = channel_weights(weights, q.shape[1])
    if not (w[0] == w[1] and (w[1] == w[2] or templates.alignment == "yaw")):
        raise InputError("the position channels must share one weight (for yaw: x and y)")
    if rank_by not in ("ubar", "u"):
        raise InputError(f"rank_by must be ubar or u, got {rank_by!r}")
    sym2, mcode = step_metric_codes(step, "l2")
    qb = bound_profile(q, templates.alignment)
    wb = bound_weights(w, templates.alignment)
    lbs = lower_bounds(qb, templates.bounds, step=step, window=window, weights=wb)
    lens = np.diff(templates.features.offsets)
    key = lbs / (0.5 * (q.shape[0] + lens)) if rank_by == "ubar" else lbs
    order = np.argsort(key, kind="stable").astype(np.int64)
    out = np.zeros(3)
    r = -1.0 if window is None else float(window)
    pruned, rejected, runs = _search_kernel(
        q, qb, templates.features.buffer, templates.bounds.buffer, templates.features.offsets, order,
        lbs, w, mcode, sym2, r, templates.alignment == "yaw", int(max_iter), rank_by == "ubar", out)
    k = int(out[0])
    if k < 0:
        raise InputError("no finite-cost alignment with any template")
    labels = templates.features.labels
    return AlignedMatch(k, float(out[1]), float(out[2]), None if labels is None else labels[k],
                        int(pruned), int(rejected), int(runs))


def aligned_distance(a: np.ndarray, b: np.ndarray, alignment: str = "rotation", *,
                     window: int | None = None, weights: np.ndarray | None = None,
                     step: str = "symmetric2", max_iter: int = MAX_ITER) -> float:
    """u_R(a, b) of two feature sequences (positions first; module docstring)."""
    from trajsig.signature.matching.dtw import band, channel_weights, step_metric_codes

    if alignment not in ALIGNMENTS:
        raise InputError(f"alignment must be one of {', '.join(ALIGNMENTS)}, got {alignment!r}")
    a = as_sequence(a, "a")
    b = as_sequence(b, "b")
    if a.shape[1] != b.shape[1] or a.shape[1] < 3:
        raise InputError("a and b need the same channels, the three positions first")
    sym2, mcode = step_metric_codes(step, "l2")
    lo, hi = band(a.shape[0], b.shape[0], window)
    u, _ = aligned_u(a, b, channel_weights(weights, a.shape[1]), mcode, sym2, lo, hi,
                     alignment == "yaw", int(max_iter))
    return float(u)
