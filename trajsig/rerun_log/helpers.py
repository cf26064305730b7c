"""Pure helpers for Rerun logging: valid runs, Frenet frames, sub-sampling, pixels, JPEG, ranges."""

from __future__ import annotations

import math

import cv2
import numpy as np

from trajsig.calibration.rig import Camera
from trajsig.signature.gaps import true_runs

# --------------------------------------------------------------------------------------------
# Pure helpers
# --------------------------------------------------------------------------------------------

def valid_runs(xyz: np.ndarray) -> list[tuple[int, int]]:
    """Maximal runs ``[start, stop)`` of consecutive finite rows of ``xyz`` (N, 3)."""
    ok = np.all(np.isfinite(np.asarray(xyz, dtype=np.float64)), axis=1)
    return [(int(a), int(b)) for a, b in true_runs(ok)]


def split_strips(xyz: np.ndarray, min_points: int = 2) -> list[np.ndarray]:
    """Polyline pieces of ``xyz`` (N, 3) between lost (NaN) rows, each (n_i, 3) with n_i ≥ ``min_points``."""
    xyz = np.asarray(xyz, dtype=np.float64)
    return [xyz[a:b] for a, b in valid_runs(xyz) if b - a >= min_points]


def frenet_frames(xyz: np.ndarray, t: np.ndarray | None = None) -> np.ndarray:
    """(N, 3, 3) Frenet frames, columns [T N B], from positions by central differences.

    Differences are taken inside each run of valid samples (never across a gap). Rows where
    the frame is undefined (lost samples, runs shorter than 3, or curvature ≈ 0 so that N is
    not determined) are NaN. For display only: the signature estimators do the real work.
    """
    xyz = np.asarray(xyz, dtype=np.float64)
    n = xyz.shape[0]
    out = np.full((n, 3, 3), np.nan)
    tt = np.arange(n, dtype=np.float64) if t is None else np.asarray(t, dtype=np.float64)
    for a, b in valid_runs(xyz):
        if b - a < 3:
            continue
        p = xyz[a:b]
        d1 = np.gradient(p, tt[a:b], axis=0)
        d2 = np.gradient(d1, tt[a:b], axis=0)
        sp = np.linalg.norm(d1, axis=1, keepdims=True)
        with np.errstate(invalid="ignore", divide="ignore"):
            tan = d1 / sp
            bn = np.cross(d1, d2)
            bnn = np.linalg.norm(bn, axis=1, keepdims=True)
            scale = np.maximum(sp[:, 0] ** 3, 1e-300)
            defined = (bnn[:, 0] / scale) * np.ptp(p, axis=0).max() > 1e-6
            bn = bn / bnn
            nrm = np.cross(bn, tan)
        frames = np.stack([tan, nrm, bn], axis=2)
        frames[~defined] = np.nan
        out[a:b] = frames
    return out


def subsample_indices(n: int, max_count: int) -> np.ndarray:
    """At most ``max_count`` evenly spread indices of ``range(n)`` (including both ends)."""
    if n <= 0 or max_count <= 0:
        return np.zeros(0, dtype=np.int64)
    if n <= max_count:
        return np.arange(n)
    return np.unique(np.round(np.linspace(0, n - 1, max_count)).astype(np.int64))


def growth_updates(n: int, point_budget: int = 4_000_000) -> np.ndarray:
    """Sample indices at which a growing polyline is re-logged in full.

    Every sample while ``n² / 2`` stays within ``point_budget`` points; beyond that, evenly
    spaced updates so that the total logged points stay ≈ ``point_budget`` (the last sample is
    always an update).
    """
    if n <= 0:
        return np.zeros(0, dtype=np.int64)
    count = int(min(n, max(2, point_budget // max(n, 1))))
    idx = subsample_indices(n, count)
    return idx


def viewer_pixels(xy: np.ndarray, s: float = 1.0) -> np.ndarray:
    """OpenCV pixel coordinates (pixel centres at integers) → Rerun image coordinates of the
    image resized by ``s`` (Rerun puts the centre of the top-left pixel at (0.5, 0.5))."""
    return (np.asarray(xy, dtype=np.float64) + 0.5) * s


def scaled_intrinsics(camera: Camera, s: float) -> tuple[np.ndarray, tuple[int, int]]:
    """(3, 3) K in Rerun image coordinates and (width, height) for images resized by ``s``."""
    K = np.array(camera.K, dtype=np.float64)
    K[0, 0] *= s
    K[1, 1] *= s
    K[0, 1] *= s
    K[0, 2] = (K[0, 2] + 0.5) * s
    K[1, 2] = (K[1, 2] + 0.5) * s
    w, h = camera.image_size
    return K, (round(w * s), round(h * s))


def encode_jpeg(image: np.ndarray, quality: int = 80, scale: float = 1.0) -> bytes:
    """JPEG bytes of a grey (H, W) or BGR (H, W, 3) uint8 image, resized by ``scale`` first."""
    img = np.asarray(image)
    if img.dtype != np.uint8:
        img = np.clip(img, 0, 255).astype(np.uint8)
    if scale != 1.0:
        h, w = img.shape[:2]
        img = cv2.resize(img, (round(w * scale), round(h * scale)), interpolation=cv2.INTER_AREA)
    ok, buf = cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_QUALITY, int(quality)])
    if not ok:  # pragma: no cover - cv2 encodes any uint8 image
        raise ValueError("could not JPEG-encode a frame")
    return buf.tobytes()


def frames_for_times(t: np.ndarray, ref_t: np.ndarray, ref_frame: np.ndarray | None,
                     rate_hz: float) -> np.ndarray:
    """Frame numbers for times ``t`` (s): matched on a reference (t, frame) table, else ``t·rate``.

    Times inside the reference span are interpolated on it; outside (or without a table) the
    frame is ``round(t · rate_hz)`` shifted to continue the table.
    """
    t = np.asarray(t, dtype=np.float64)
    if ref_frame is None or len(ref_t) < 2:
        return np.rint(t * rate_hz).astype(np.int64)
    ref_t = np.asarray(ref_t, dtype=np.float64)
    ref_frame = np.asarray(ref_frame, dtype=np.float64)
    f = np.interp(t, ref_t, ref_frame)
    lo, hi = t < ref_t[0], t > ref_t[-1]
    f[lo] = ref_frame[0] + (t[lo] - ref_t[0]) * rate_hz
    f[hi] = ref_frame[-1] + (t[hi] - ref_t[-1]) * rate_hz
    return np.rint(f).astype(np.int64)


def rate_of(t: np.ndarray) -> float:
    """Sample rate (Hz) of times ``t`` (s): 1 / median interval; 25 for fewer than 2 samples."""
    d = np.diff(np.asarray(t, dtype=np.float64))
    return float(1.0 / np.median(d)) if d.size else 25.0


def _arrow_length(xyz: np.ndarray, fraction: float) -> float:
    ok = np.all(np.isfinite(xyz), axis=1)
    if not np.any(ok):
        return 0.0
    return float(fraction * np.linalg.norm(np.ptp(xyz[ok], axis=0)))


# --------------------------------------------------------------------------------------------
# Blueprint
# --------------------------------------------------------------------------------------------

def robust_range(values: np.ndarray, lo_pct: float = 2.0, hi_pct: float = 98.0,
                 pad: float = 0.15) -> tuple[float, float] | None:
    """A plot range covering the bulk of ``values`` (percentiles, padded), or None.

    The range is then widened, if needed, to hold at least two multiples of the decade step
    ``10**floor(log10(span))`` (the y-axis labels of the viewer's plots), so that every plot has
    at least two labelled ticks.
    """
    v = np.asarray(values, dtype=np.float64)
    v = v[np.isfinite(v)]
    if v.size < 2:
        return None
    lo, hi = (float(x) for x in np.percentile(v, [lo_pct, hi_pct]))
    span = hi - lo
    if not span > 0:
        span = max(abs(hi), 1e-12)
    lo, hi = lo - pad * span, hi + pad * span
    step = 10.0 ** math.floor(math.log10(hi - lo))
    ticks = math.floor(hi / step) - math.ceil(lo / step) + 1
    if ticks < 2:
        down = lo - (math.ceil(lo / step) - 1) * step   # widen downwards to the next tick below
        up = (math.floor(hi / step) + 1) * step - hi     # or upwards to the next tick above
        margin = 0.03 * (hi - lo + min(down, up))
        if ticks == 0:
            lo, hi = lo - down - margin, hi + up + margin
        elif down <= up:
            lo -= down + margin
        else:
            hi += up + margin
    return float(lo), float(hi)
