"""The τ smoothing's own bias and the MSE rule for its half-width (:mod:`signature.estimation.tau_smoothing`).

The smoothed τ at sample i is Σ_x a(x) τ̂_{i+x}, the weighted local quadratic regression over
± h samples. Where τ bends along the samples faster than a quadratic follows, it is biased:
E[smoothed] − τ_i = Σ_x a(x) (τ_{i+x} − τ_i) = Σ_x a(x) (τ‴ x³/6 + τ⁗ x⁴/24 + …), which the
moment conditions Σ a = 1, Σ a x = Σ a x² = 0 leave of third order in h for the asymmetric
precision weights (and of fourth for symmetric ones). It grows like h³…h⁴, so a wider smoothing
needs it in its standard error (describe's h = 0.5 m_τ is fixed: the half-width rule below
is skipped with one candidate).

Estimate (the same construction as the fits' bias term, :mod:`signature.estimation.bias_term`):
the difference d = Σ_x (a(x) − a₄(x)) τ̂_{i+x} between the quadratic and a quartic regression
(two degrees higher) with the same weights and window. A quartic reproduces the x³ and x⁴ terms,
so E[d] is the quadratic's bias up to fifth-order terms. d is linear in the τ estimates, so its
noise variance is known: v_d = g ᵀ R g with g_x = (a(x) − a₄(x)) n_{i+x} (n the noise se of the τ
estimates and R their correlation, as for the smoothed value). d² − v_d is an unbiased estimate of
the squared bias at one sample; it is averaged over ± 2h samples (:data:`AVERAGE`; one sample's
value scatters like a χ² with one degree of freedom, and ± h left the se too wide on the held-out
curves) and clipped at 0:

    B²_i = max(0, mean_{|j − i| ≤ 2h} (d_j² − v_d,j)).

What it does not see: the fits' own bias b in the τ estimates is treated as the sample's own
(as before); where it varies along the samples the quartic follows part of it, so B² also
counts some of it (on the sharp family at noise 2e-3, with τ constant, √B² matched the Monte
Carlo bias of describe's τ: 0.298 against 0.297 of the rms error).

The half-width (:func:`choose_half_width`): h = round(f · m_τ) for the fraction f among
:data:`FRACTIONS` whose estimated mean squared error of the smoothed τ, n_sᵀ R n_s + b² + B² per
sample (n_s the smoothed value's noise weights, b the sample's own fit-bias estimate), capped by
the sample's unsmoothed se² (where the smoothing would not win, the sample keeps its value), has
the least median over the usable samples (the median: the accuracy is judged by the median
error, and it is not moved by the few samples whose se is orders of magnitude larger near the
stops). describe uses one candidate, f = 0.5 (:data:`FRACTIONS`): on bench_uncertainty's
held-out families (128 paired draws, session 13) the rule among (0.35, 0.5, 0.7) was more
accurate on most rows (bump N = 180: 2.54e-2 against 2.76e-2 at f = 0.5 and 2.94e-2 at 0.35
without B²), but the rule alone cost 1.0–1.5 ms at 2000 samples, over the standard errors'
budget (docs/estimation.md, "Session 13"). With one candidate the rule is skipped: B² of that h.

Cost: one vectorised pass for all the candidates from the windows' own sums (the moments
S₀…S₈ and value sums V₀…V₄ of each candidate's kernel by two matrix products of the gathered
windows of the widest one, each candidate's kernel rows zero-padded to it; the quadratic's and
the quartic's weights by one batched solve each; R of a narrower window is the central block of
the widest one's) at the evaluation samples: the whole grid of every h₀-th sample (h₀ the
narrowest candidate; the last sample included; the ± 2h averages see 5–17 grid values), O(N/h₀)
of them, B² interpolated linearly in between. The grid is processed in chunks of :data:`CHUNK`
window elements with one common weight scale, so memory stays bounded and the values do not
depend on the chunking. (Until session 13's issue 13, above 256 grid samples only 16 runs of 16
grid samples were evaluated and B² interpolated across the gaps: above ~256·h₀ samples a τ
feature between the runs was not seen: √B² at a τ bump 0–0.010 against 0.049 on the whole
grid, tests/signature/test_tau_smoothing_bias.py.) What depends only
on the sizes (the evaluation samples, the bounds of the averages) is cached (:func:`_layout`).
Of length N only the final interpolation; no compiled code. Measured: docs/estimation.md ("The
smoothing's own bias").
"""

from __future__ import annotations

from collections.abc import Callable
from functools import lru_cache

import numpy as np
from trajsig.signature.estimation.tau_smoothing_inputs import block_inputs, usable

FRACTIONS = (0.5,)
"""Candidate half-widths of the smoothing as fractions of τ's r‴ half-width m_τ. With one
candidate (describe's default) the MSE rule (:func:`choose_half_width`) is skipped and that h
is used; with several the rule chooses among them (kept for experiments, and exercised by
tests/signature/test_tau_smoothing_bias.py with several fractions)."""

CHUNK = 1 << 15
"""Window elements per chunk of the evaluation grid: the windows (G, 2H+1) are gathered and
solved :data:`CHUNK` // (2H+1) evaluation samples at a time (at least one), so no temporary is
larger than a few × CHUNK values whatever N (every grid sample is evaluated). A chunk's arrays
take ~23 bytes per element: at 2¹⁷ they raised describe()'s traced peak at 10⁵ samples from 391
to 421 bytes/sample (over the 400 of issue 16); at 2¹⁵ it is 392 and the 10⁶ call costs the same
(0.647 against 0.645 s CPU, session 13, lead)."""

AVERAGE = 2.0
"""The squared-bias estimates are averaged over ± AVERAGE·h samples."""

MIN_SAMPLES = 7
"""A window with fewer weighted samples gives no estimate (the quartic needs 5, and with 5 or 6
it nearly interpolates)."""


def eval_samples(n: int, step: int) -> np.ndarray:
    """(G,) sorted int64 evaluation samples of n samples: every ``step``-th, the last sample
    included (G = ⌈(n − 1)/step⌉ + 1). Read-only (cached, :func:`_layout`)."""
    return _layout(int(n), max(1, int(step)), (1,))[0]


@lru_cache(maxsize=32)
def _layout(n: int, step: int, hs: tuple[int, ...]) -> tuple[np.ndarray, ...]:
    """What depends only on the sizes (cached, read-only, O(N/step)): the evaluation samples
    ``at`` (G,) (:func:`eval_samples`) and per candidate h the bounds (K, G) of the evaluation
    samples within ± :data:`AVERAGE`·h (:func:`bias2_at`)."""
    at = np.arange(0, n, step, dtype=np.int64)
    if at[-1] != n - 1:
        at = np.append(at, n - 1)
    radius = np.array([max(1, round(AVERAGE * h)) for h in hs])[:, None]
    lo = np.searchsorted(at, at[None, :] - radius, side="left")
    hi = np.searchsorted(at, at[None, :] + radius, side="right")
    out = (at, lo, hi)
    for z in out:
        z.flags.writeable = False
    return out


def window_indices(at: np.ndarray, n: int, big: int, edge: int) -> tuple[np.ndarray, np.ndarray]:
    """The clipped sample indices (G, 2·big+1) of the windows ± big around the evaluation samples
    ``at`` (G,) of n samples, and which of them are inside the data outside the first and last
    ``edge`` samples (a clipped index is not usable)."""
    idx = at[:, None] + np.arange(-big, big + 1)[None, :]
    j = idx.clip(edge, max(edge, n - 1 - edge))
    return j, idx == j


@lru_cache(maxsize=16)
def _whole_grid_windows(n: int, step: int, big: int, edge: int) -> tuple[np.ndarray, np.ndarray]:
    """:func:`window_indices` of the whole grid of :func:`eval_samples` (n, step) when it is one
    chunk (≤ :data:`CHUNK` elements, ≤ 0.3 MB per entry); cached, read-only."""
    out = window_indices(_layout(n, step, (1,))[0], n, big, edge)
    for z in out:
        z.flags.writeable = False
    return out


@lru_cache(maxsize=64)
def _rows(hs: tuple[int, ...]) -> tuple[np.ndarray, np.ndarray]:
    """((9K, 2H+1) the candidates' kernel rows K(x) u^j, u = x/(h+1), j = 0..8, zero outside
    their ± h (H = max(hs); u scaled so that the quartic's moments are of order one), (K, 2H+1)
    their supports); cached, read-only."""
    big = max(hs)
    x = np.arange(-big, big + 1, dtype=np.float64)
    rows = np.zeros((len(hs), 9, x.size))
    for c, h in enumerate(hs):
        u = x / (h + 1)
        rows[c] = np.where(np.abs(x) <= h, 1.0 - u * u, 0.0) * u[None, :] ** np.arange(9)[:, None]
    support = (rows[:, 0] > 0.0).astype(np.float64)
    rows = rows.reshape(-1, x.size)
    rows.flags.writeable = support.flags.writeable = False
    return rows, support


_EYE5 = np.eye(5)
_EYE5.flags.writeable = False


def _first_rows(hankel: np.ndarray, enough: np.ndarray) -> np.ndarray:
    """(G, K, q) first rows of the inverses of the (G, K, q, q) moment matrices (the regression
    weights' polynomial coefficients); a batched solve, or where one of them is singular in
    floating point (weights so unequal that a window's moments vanish) one by one, NaN for the
    singular ones (and ``enough`` set False there, in place)."""
    rhs = np.zeros((*hankel.shape[:-1], 1))
    rhs[..., 0, 0] = 1.0
    try:
        return np.linalg.solve(hankel, rhs)[..., 0]
    except np.linalg.LinAlgError:
        out = np.full(hankel.shape[:-1], np.nan)
        for gk in np.ndindex(*hankel.shape[:2]):
            try:
                out[gk] = np.linalg.solve(hankel[gk], rhs[gk])[:, 0]
            except np.linalg.LinAlgError:
                enough[gk] = False
        return out


def differences(w: np.ndarray, wv: np.ndarray, wn: np.ndarray, use: np.ndarray, hs: list[int],
                corr: np.ndarray, quadratic_variance: bool = True) -> tuple[np.ndarray, ...]:
    """For each half-width of ``hs`` (K,) at G samples: d (quadratic − quartic smoothed value,
    1/L), its noise variance v_d and the quadratic's noise variance (1/L²), each (K, G); NaN where
    the sample is not usable or a window has fewer than :data:`MIN_SAMPLES` weighted samples.

    One pass for all candidates from the windows' own sums: the moments S_j = Σ K(x) u^j w
    (j = 0..8) and the value sums V_j = Σ K(x) u^j w v (j = 0..4) by two matrix products, the
    regression weights' polynomials (c₀ + c₁u + c₂u², the quartic's) by one batched solve of the
    (K·G) Hankel systems [S_{j+k}] for both degrees, and the two noise variances as gᵀ R g of the
    weights' windows.

    Parameters
    ----------
    w, wv, wn : (G, 2H+1) windows of the precision weights, × values, × noise se (H = max(hs);
        :func:`~signature.estimation.tau_smoothing_inputs.block_inputs` gathered at the windows).
    use : (G,) whether the centre sample is usable.
    corr : (2H+1, 2H+1) the noise correlation at lags x − y (a narrower window's is its central
        block).
    quadratic_variance : False leaves the quadratic's noise variance out (NaN; only the rule
        among several candidates needs it).
    """
    rows, support = _rows(tuple(hs))
    k, g = len(hs), w.shape[0]
    span = rows.shape[1]
    mom = (w @ rows.T).reshape(g, k, 9)
    val = (wv @ rows.T).reshape(g, k, 9)[:, :, :5]
    enough = ((w > 0.0).astype(np.float64) @ support.T >= MIN_SAMPLES) & use[:, None]  # (G, K)
    idx = np.arange(5)
    hankel = mom[:, :, idx[:, None] + idx[None, :]]  # (G, K, 5, 5)
    hankel[~enough] = _EYE5  # no estimate there (and no singular system)
    quad = np.zeros((g, k, 5))
    quad[:, :, :3] = _first_rows(hankel[:, :, :3, :3], enough)
    coef = np.stack([quad, quad - _first_rows(hankel, enough)])  # (2, G, K, 5): a, a − a₄
    d = np.einsum("gkj,gkj->kg", coef[1], val)
    # the weights' polynomials on the window: (2, G, K, 5) @ (K, 5, span) → (2, K, G, span)
    # the weights' polynomials on each candidate's own window ± h (the central columns: a
    # narrower candidate's products are not padded to the widest window) and their noise variances
    big = span // 2
    var = np.full((2, k, g), np.nan)
    first = 0 if quadratic_variance else 1
    for c, h in enumerate(hs):
        cols = slice(big - h, big + h + 1)
        poly = coef[first:, :, c] @ rows.reshape(k, 9, span)[c, :5, cols]  # (2, G, 2h+1)
        f = (poly * wn[None, :, cols]).reshape(-1, 2 * h + 1)
        var[first:, c] = np.einsum("ij,ij->i", f @ corr[cols, cols], f).reshape(2 - first, g)
    bad = ~enough.T | ~np.isfinite(coef[1, :, :, 0]).T
    d[bad] = np.nan
    var[:, bad] = np.nan
    return d, var[1], var[0]


def grid_differences(values: np.ndarray, se: np.ndarray, bias: np.ndarray, at: np.ndarray,
                     hs: list[int], corr: np.ndarray, edge: int,
                     quadratic_variance: bool = True) -> tuple[np.ndarray, ...]:
    """:func:`differences` at every evaluation sample of ``at`` (G,), in chunks of
    :data:`CHUNK` window elements, from the smoothing's own per-sample inputs
    (:func:`~signature.estimation.tau_smoothing_inputs.block_inputs`) with one common weight
    scale.

    Returns
    -------
    use : (G,) whether the sample is usable.
    d, v_d, nv : (K, G) as :func:`differences` (1/L, 1/L², 1/L²).
    """
    n, big = values.shape[0], max(hs)
    step = max(1, CHUNK // (2 * big + 1))
    # the smoothing's own per-sample inputs (tau_smoothing_inputs), once for all chunks, with one
    # weight scale s₀: the smallest usable se the windows see (the fits do not depend on it)
    seen = usable(values, se, 0, n, edge)
    if at.size > 1 and int(np.diff(at).max()) > 2 * big + 1:  # windows that leave samples out
        j, inside = window_indices(at, n, big, edge)
        covered = np.zeros(n, dtype=bool)
        covered[j[inside]] = True
        seen &= covered
    s0 = float(se[seen].min()) if seen.any() else np.inf
    if np.isfinite(s0):
        w_all, wv_all, wn_all, ok = block_inputs(values, se, bias, 0, n, edge, s0)[:4]
    else:  # no usable sample: no weight anywhere
        w_all = wv_all = wn_all = np.zeros(n)
        ok = np.zeros(n, dtype=bool)
    use = np.zeros(at.size, dtype=bool)
    out = np.full((3, len(hs), at.size), np.nan)
    for a in range(0, at.size, step):
        part = slice(a, min(a + step, at.size))
        j, inside = (_whole_grid_windows(n, int(at[1] - at[0]) if at.size > 1 else 1, big, edge)
                     if step >= at.size else window_indices(at[part], n, big, edge))
        u = ok[at[part]]  # the centre sample (a clipped centre is an edge sample: not usable)
        use[part] = u
        if u.any():
            w, wv, wn = (np.where(inside, z[j], 0.0) for z in (w_all, wv_all, wn_all))
            out[:, :, part] = differences(w, wv, wn, u, hs, corr, quadratic_variance)
    return use, out[0], out[1], out[2]


def bias2_at(d: np.ndarray, vd: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """(K, G) B² = max(0, mean over ± :data:`AVERAGE`·h samples of the finite d² − v_d) at the
    evaluation samples for each candidate h (rows of d, v_d (K, G)); the evaluation samples
    within ± AVERAGE·h of sample g are lo[k, g] .. hi[k, g] − 1 (:func:`_layout`); 0 where there
    is no estimate."""
    e = d * d - vd
    fin = np.isfinite(e)
    k, g = e.shape
    sums = np.zeros((2, k, g + 1))
    np.cumsum(np.where(fin, e, 0.0), axis=1, out=sums[0, :, 1:])
    np.cumsum(fin, axis=1, out=sums[1, :, 1:])
    rk = np.arange(k)[:, None]
    win = sums[:, rk, hi] - sums[:, rk, lo]
    return np.maximum(win[0] / np.maximum(win[1], 1.0), 0.0)


def choose_half_width(values: np.ndarray, se: np.ndarray, bias: np.ndarray, tau_half_width: int,
                      corr_of: Callable[[int], np.ndarray], edge: int) -> tuple[int, np.ndarray | None]:
    """The MSE rule (module docstring): h = round(f·m_τ), f in :data:`FRACTIONS`, with the least
    median estimated squared error of the smoothed τ over the usable evaluation samples.

    Parameters
    ----------
    values, se, bias : (N,) τ (1/L), its se and the fit-bias part of the se (1/L).
    tau_half_width : m_τ, samples.
    corr_of : callable h → (2h+1, 2h+1) noise correlation matrix of the τ estimates.
    edge : samples at each end that are neither smoothed nor used.

    Returns
    -------
    h : the chosen half-width (0: no usable sample; the narrowest candidate with B² = 0 where no
        window has :data:`MIN_SAMPLES` weighted samples).
    b2 : (N,) B² (1/L²) of the chosen h at every sample, or None when h is 0.
    """
    n = values.shape[0]
    hs = sorted({round(f * int(tau_half_width)) for f in FRACTIONS} - {0})
    if not hs:
        return 0, None
    at, lo, hi = _layout(n, hs[0], tuple(hs))
    use, d, vd, nv = grid_differences(values, se, bias, at, hs, corr_of(hs[-1]), int(edge),
                                      quadratic_variance=len(hs) > 1)
    if not use.any():
        return 0, None
    b2 = bias2_at(d, vd, lo, hi)
    if len(hs) == 1:  # one candidate (describe's default): no rule to evaluate
        return hs[0], np.interp(np.arange(n, dtype=np.float64), at.astype(np.float64), b2[0])
    own = at[use]
    s2 = se[own] ** 2
    own_b2 = np.minimum(np.where(bias[own] >= 0, bias[own], 0.0) ** 2, s2)
    with np.errstate(invalid="ignore"):
        mse = np.minimum(nv[:, use] + own_b2 + b2[:, use], s2)  # NaN where no estimate
    ok = np.isfinite(mse)
    if not ok.any():  # no window is long enough for the quartic (short τ fits): no B² estimate
        return hs[0], np.zeros(n)
    # the median of each candidate's finite values (NaNs sort last; inf where a candidate has none)
    srt = np.sort(mse, axis=1)
    cnt = ok.sum(axis=1)
    rk = np.arange(cnt.size)
    mid = np.maximum(cnt - 1, 0)
    score = np.where(cnt > 0, 0.5 * (srt[rk, mid // 2] + srt[rk, (mid + 1) // 2]), np.inf)
    c = int(np.argmin(score))
    return hs[c], np.interp(np.arange(n, dtype=np.float64), at.astype(np.float64), b2[c])


def smoothing_bias2(values: np.ndarray, se: np.ndarray, bias: np.ndarray, h: int, corr: np.ndarray,
                    edge: int, step: int | None = None) -> np.ndarray:
    """(N,) B² (1/L²) of the smoothing of half-width h at every sample (module docstring), from
    the evaluation samples of grid step ``step`` (default h; linear interpolation in between)."""
    n = values.shape[0]
    if h == 0:
        return np.zeros(n)
    at, lo, hi = _layout(n, h if step is None else max(1, int(step)), (int(h),))
    use, d, vd, _ = grid_differences(values, se, bias, at, [int(h)], corr, int(edge),
                                     quadratic_variance=False)
    if not use.any():
        return np.zeros(n)
    return np.interp(np.arange(n, dtype=np.float64), at.astype(np.float64), bias2_at(d, vd, lo, hi)[0])
