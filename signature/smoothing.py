"""Trajectory smoothers of Wu & Li (2010) Section 6.1 / Fig. 6: an adaptive moving average and a
wavelet smoother, usable alone or chained (:func:`chain`).

Both keep the number of samples and the times, keep lost (NaN) samples lost, and smooth each
contiguous run of valid samples on its own (nothing is averaged across a gap).

Adaptive moving average
    A centred window of ``span`` samples (odd: 3, 7, 11, 15, …). At sample i the half-width k
    is the largest k ≤ (span−1)/2 such that the path turns by at most ``max_turn`` at scale k
    anywhere in the window, the turn at scale k at sample j being the angle between
    P_j − P_{j−k} and P_{j+k} − P_j (measuring at the window's own scale keeps the test robust
    to sample noise). On smooth stretches the window is full width; near a sharp corner it
    shrinks (to about half the distance to the corner, nothing at the corner), so corners
    survive. At the ends of a run the window shrinks to stay centred, so end points are kept.

Wavelet smoother (PyWavelets)
    Multilevel DWT (default ``db4``) with antisymmetric (``antireflect``) boundary extension,
    which continues value and slope across each end; detail coefficients of the chosen
    ``levels`` (1 = finest) are thresholded (soft, universal threshold σ√(2 ln n), σ = MAD/0.6745
    of the finest-level details); finer levels than the chosen ones are removed (``finest``);
    the reconstruction is cropped to the input length.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, fields
from enum import StrEnum
from typing import TYPE_CHECKING, ClassVar

import numpy as np
from trajsig.signature.errors import InputError
from trajsig.signature.gaps import true_runs
from trajsig.signature.trajectory import Trajectory

if TYPE_CHECKING:
    import pywt

DEFAULT_MAX_TURN = np.pi / 4


def _per_run(traj: Trajectory, fn: Callable[[np.ndarray], np.ndarray], min_len: int) -> np.ndarray:
    xyz = np.array(traj.xyz)
    for a, b in true_runs(traj.valid):
        if b - a >= min_len:
            xyz[a:b] = fn(traj.xyz[a:b])
    return xyz


def _turn(p: np.ndarray, k: int) -> np.ndarray:
    """(n,) turning angle at scale k (indices clipped at the ends; 0 where undefined)."""
    n = p.shape[0]
    i = np.arange(n)
    a = p - p[np.maximum(i - k, 0)]
    b = p[np.minimum(i + k, n - 1)] - p
    cross = np.linalg.norm(np.cross(a, b), axis=1)
    dot = np.einsum("ij,ij->i", a, b)
    ang = np.arctan2(cross, dot)
    ang[(np.linalg.norm(a, axis=1) == 0) | (np.linalg.norm(b, axis=1) == 0)] = 0.0
    return ang


def adaptive_half_widths(xyz: np.ndarray, span: int, max_turn: float = DEFAULT_MAX_TURN) -> np.ndarray:
    """(n,) int half-width of the adaptive window at each sample of one valid run (n, 3)."""
    n = xyz.shape[0]
    m = (span - 1) // 2
    i = np.arange(n)
    kmax = np.minimum(np.minimum(i, n - 1 - i), m)
    from scipy.ndimage import maximum_filter1d  # imported where used: start-up (docs/performance.md)

    k_i = np.zeros(n, dtype=np.int64)
    for k in range(1, m + 1):
        worst = maximum_filter1d(_turn(xyz, k), size=2 * k + 1, mode="nearest")
        k_i = np.where((worst <= max_turn) & (k <= kmax), k, k_i)
    return k_i


def _moving_average_run(p: np.ndarray, span: int, adaptive: bool, max_turn: float) -> np.ndarray:
    n = p.shape[0]
    if adaptive:
        k = adaptive_half_widths(p, span, max_turn)
    else:
        i = np.arange(n)
        k = np.minimum(np.minimum(i, n - 1 - i), (span - 1) // 2)
    origin = p[0]
    c = np.concatenate([np.zeros((1, 3)), np.cumsum(p - origin, axis=0)])
    i = np.arange(n)
    return origin + (c[i + k + 1] - c[i - k]) / (2 * k + 1)[:, None]


def moving_average(traj: Trajectory, span: int = 7, *, adaptive: bool = True,
                   max_turn: float = DEFAULT_MAX_TURN) -> Trajectory:
    """Adaptive centred moving average (module docstring).

    Args:
        traj: trajectory (NaN rows preserved).
        span: window length in samples, odd ≥ 1 (1 = no smoothing).
        adaptive: shrink the window where the path turns by more than ``max_turn``; False
            gives a plain centred moving average (shrinking only at the ends).
        max_turn: turning-angle limit in radians (0 < max_turn ≤ π).
    """
    if not isinstance(span, (int, np.integer)) or span < 1 or span % 2 == 0:
        raise InputError(f"moving-average span must be an odd number of samples >= 1, got {span}")
    if not 0 < max_turn <= np.pi:
        raise InputError(f"max_turn must be in (0, π] radians, got {max_turn}")
    if span == 1:
        return traj
    xyz = _per_run(traj, lambda p: _moving_average_run(p, int(span), adaptive, float(max_turn)), 3)
    return traj.with_xyz(xyz)


def _wavelet_run(x: np.ndarray, wav: pywt.Wavelet, levels: tuple[int, ...], finest: str,
                 mode: str, threshold: float | None) -> np.ndarray:
    import pywt

    n = x.shape[0]
    maxlev = pywt.dwt_max_level(n, wav.dec_len)
    use = tuple(lv for lv in levels if lv <= maxlev)
    if maxlev < 1 or not use:
        return x
    top = max(use)
    out = np.empty_like(x)
    for c in range(x.shape[1]):
        coeffs = pywt.wavedec(x[:, c], wav, mode="antireflect", level=top)
        # coeffs = [cA_top, cD_top, ..., cD_1]; detail of level L is coeffs[top - L + 1]
        d1 = coeffs[-1]
        sigma = np.median(np.abs(d1 - np.median(d1))) / 0.6745 if threshold is None else 0.0
        lam = sigma * np.sqrt(2.0 * np.log(n)) if threshold is None else float(threshold)
        for lv in range(1, top + 1):
            idx = top - lv + 1
            if lv in use:
                if lam > 0:  # a zero threshold is the identity (pywt's soft rule gives 0/0 there)
                    coeffs[idx] = pywt.threshold(coeffs[idx], lam, mode=mode)
            elif lv < min(use) and finest == "zero":
                coeffs[idx] = np.zeros_like(coeffs[idx])
        out[:, c] = pywt.waverec(coeffs, wav, mode="antireflect")[:n]
    return out


def wavelet(traj: Trajectory, wavelet: str = "db4", levels: Sequence[int] = (2, 3, 4, 5), *,
            mode: str = "soft", threshold: float | None = None, finest: str = "zero") -> Trajectory:
    """Wavelet-threshold smoother (module docstring).

    Args:
        traj: trajectory (NaN rows preserved; runs too short for one decomposition level are
            left unchanged).
        wavelet: a discrete PyWavelets wavelet name (``db4``, ``sym8``, ``coif3``, ...).
        levels: detail levels to threshold, 1 = finest; levels beyond what a run's length
            allows are skipped.
        mode: ``soft`` or ``hard`` thresholding.
        threshold: fixed threshold in L; None = universal threshold from the finest details.
        finest: what to do with detail levels finer than min(levels): ``zero`` (remove) or
            ``keep``.
    """
    import pywt  # imported where used: start-up (docs/performance.md)

    try:
        wav = pywt.Wavelet(wavelet)
    except ValueError:
        raise InputError(f"unknown discrete wavelet {wavelet!r} (e.g. db4, sym8, coif3)") from None
    lv = tuple(sorted({int(v) for v in levels}))
    if not lv or lv[0] < 1:
        raise InputError(f"wavelet levels must be integers >= 1, got {list(levels)}")
    if mode not in ("soft", "hard"):
        raise InputError(f"wavelet threshold mode must be 'soft' or 'hard', got {mode!r}")
    if finest not in ("zero", "keep"):
        raise InputError(f"finest must be 'zero' or 'keep', got {finest!r}")
    if threshold is not None and not (np.isfinite(threshold) and threshold >= 0):
        raise InputError(f"wavelet threshold must be a non-negative number, got {threshold}")
    xyz = _per_run(traj, lambda p: _wavelet_run(p, wav, lv, finest, mode, threshold), 2)
    return traj.with_xyz(xyz)


class Smoother(StrEnum):
    """The smoothers (the closed set of ``--smooth``/``--method`` names)."""

    MOVING_AVERAGE = "moving-average"
    WAVELET = "wavelet"


JsonValue = str | int | float | bool | None | list[int]
"""A smoother option as stored in JSON (model files, report.json)."""


@dataclass(frozen=True)
class MovingAverage:
    """One adaptive moving-average step (:func:`moving_average`); ``max_turn`` in rad."""

    span: int = 7
    adaptive: bool = True
    max_turn: float = DEFAULT_MAX_TURN
    method: ClassVar[Smoother] = Smoother.MOVING_AVERAGE

    def apply(self, traj: Trajectory) -> Trajectory:
        """The smoothed trajectory (same samples; NaN rows stay NaN)."""
        return moving_average(traj, self.span, adaptive=self.adaptive, max_turn=self.max_turn)


@dataclass(frozen=True)
class Wavelet:
    """One wavelet-threshold step (:func:`wavelet`); ``threshold`` in L (None: universal)."""

    wavelet: str = "db4"
    levels: tuple[int, ...] = (2, 3, 4, 5)
    mode: str = "soft"
    threshold: float | None = None
    finest: str = "zero"
    method: ClassVar[Smoother] = Smoother.WAVELET

    def __post_init__(self) -> None:
        object.__setattr__(self, "levels", tuple(int(v) for v in self.levels))

    def apply(self, traj: Trajectory) -> Trajectory:
        """The smoothed trajectory (same samples; NaN rows stay NaN)."""
        return wavelet(traj, self.wavelet, self.levels, mode=self.mode, threshold=self.threshold,
                       finest=self.finest)


SmoothStep = MovingAverage | Wavelet
"""One step of a smoothing chain."""

SMOOTHERS: dict[Smoother, type[MovingAverage] | type[Wavelet]] = {
    Smoother.MOVING_AVERAGE: MovingAverage,
    Smoother.WAVELET: Wavelet,
}
"""Registry: smoother name → its step type."""


def smoother(name: str) -> Smoother:
    """The :class:`Smoother` called ``name``; InputError naming the choices otherwise."""
    try:
        return Smoother(name)
    except ValueError:
        raise InputError(f"unknown smoother {name!r} (choose from {', '.join(Smoother)})") from None


def step_options(step: SmoothStep) -> dict[str, JsonValue]:
    """The step's options that differ from the smoother's defaults, JSON-ready (levels as a list)."""
    default = type(step)()
    out: dict[str, JsonValue] = {}
    for k, v in asdict(step).items():
        if v != getattr(default, k):
            out[k] = list(v) if isinstance(v, tuple) else v
    return out


def make_step(name: str, options: Mapping[str, object] | None = None) -> SmoothStep:
    """A smoothing step from its name and options (as stored in JSON); unknown options raise."""
    cls = SMOOTHERS[smoother(name)]
    opts = dict(options or {})
    known = {f.name for f in fields(cls)}
    bad = sorted(set(opts) - known)
    if bad:
        raise InputError(f"smoother {name!r}: unknown option(s) {', '.join(bad)}")
    try:
        return cls(**opts)  # type: ignore[arg-type]
    except (TypeError, ValueError) as e:
        raise InputError(f"smoother {name!r}: bad options {opts!r} ({e})") from None


def chain(traj: Trajectory, steps: Sequence[SmoothStep]) -> Trajectory:
    """Apply smoothing steps in order (an empty chain returns ``traj``).

    Parameters
    ----------
    traj : Trajectory
        N samples; lost (NaN) samples stay lost.
    steps : sequence of MovingAverage | Wavelet
        The chain, first step first.

    Returns
    -------
    Trajectory
        The same N samples and times, smoothed.
    """
    for step in steps:
        traj = step.apply(traj)
    return traj
