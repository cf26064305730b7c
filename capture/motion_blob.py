"""Moving round blobs (a thrown ball) in one view of a static camera: background + motion.

Grey footage gives no colour to segment by, but a static camera gives a background. Per view:

1. **Background**: the per-pixel median of the first frames (:func:`median_background`); a fast
   ball is at any pixel in only a few of them, so the median is the empty scene. Afterwards it
   adapts slowly outside the foreground (:meth:`BlobDetector.update_background`).
2. **Foreground**: ``|frame - background|`` above ``k`` times the frame's robust noise level
   (1.4826 x the median absolute difference) and at least ``min_contrast`` grey levels; a 3x3
   opening removes compression speckle.
3. **Candidates**: outer contours (OpenCV) with an area in range, a circularity 4 pi A / P^2
   (a motion-blurred disk is a stadium, 0.69 at aspect 3) and a share of pixels that changed
   since the previous frame (motion).
4. **Refinement** of each candidate in a box around it: Otsu's threshold of the smoothed
   difference image (the blob's edge at about half its contrast, whatever the contrast), the
   largest outline, an ellipse fitted to it (``cv2.fitEllipse``). The centre is the ellipse
   centre (distorted px); the **diameter** is the ellipse's minor axis fitted to the outline
   *undistorted* (px of the ideal pinhole camera), so motion blur, which stretches the blob
   along its path, does not enlarge it and lens distortion does not change it.

All image operations are OpenCV's; only the per-candidate bookkeeping is Python.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import cv2
import numpy as np
from trajsig.calibration.rig import Camera
from trajsig.capture.errors import CaptureError

__all__ = ["Blob", "BlobConfig", "BlobDetector", "median_background", "to_grey"]


@dataclass(frozen=True)
class BlobConfig:
    """Moving-blob detection parameters (pixels of the full-resolution frame).

    Attributes:
        bg_frames: frames whose per-pixel median is the initial background.
        k_sigma: foreground threshold in units of the frame's robust noise level.
        min_contrast: lowest foreground threshold (grey levels).
        min_area, max_area_fraction: blob area range (px², fraction of the frame).
        min_circularity: lowest 4 pi A / P^2 of the outline.
        min_fill: lowest area / (pi a b) of the refined ellipse (a, b semi-axes).
        max_aspect: highest major / minor axis of the refined ellipse (motion blur).
        min_motion: lowest share of the blob's pixels that changed since the previous frame.
        max_blobs: most candidates kept per frame (best first).
        bg_rate: background adaptation rate per frame outside the foreground (0: frozen).
        lookback: difference images kept for :meth:`BlobDetector.find_near` (frames back).
        refine_passes: most half-contrast outline passes, each about the previous centre and size.
    """

    bg_frames: int = 15
    k_sigma: float = 6.0
    min_contrast: float = 4.0
    min_area: float = 12.0
    max_area_fraction: float = 0.05
    min_circularity: float = 0.5
    min_fill: float = 0.7
    max_aspect: float = 3.5
    min_motion: float = 0.1
    max_blobs: int = 12
    bg_rate: float = 0.02
    lookback: int = 3
    refine_passes: int = 1

    def __post_init__(self) -> None:
        if self.bg_frames < 3:
            raise CaptureError("the background needs at least 3 frames")
        if not (self.k_sigma > 0 and self.min_contrast >= 0 and self.min_area > 0
                and 0 < self.max_area_fraction <= 1 and 0 <= self.min_circularity <= 1
                and 0 <= self.min_fill <= 1 and self.max_aspect >= 1 and 0 <= self.min_motion <= 1
                and self.max_blobs >= 1 and 0 <= self.bg_rate < 1 and self.lookback >= 1):
            raise CaptureError("invalid moving-blob parameters")


@dataclass(frozen=True)
class Blob:
    """One round moving blob in one view.

    Attributes:
        centre: (2,) ellipse centre (distorted px).
        diameter: minor axis of the ellipse fitted to the undistorted outline (px).
        length: major axis of that ellipse (px; longer than ``diameter`` under motion blur).
        area: refined blob area (px²).
        circularity: 4 pi A / P^2 of the detection outline (0..1).
        contrast: median |frame - background| inside the blob (grey levels).
        score: ranking score (0..1; circularity x fill).
    """

    centre: np.ndarray
    diameter: float
    length: float
    area: float
    circularity: float
    contrast: float
    score: float

    @property
    def radius(self) -> float:
        """Half the diameter (px)."""
        return 0.5 * self.diameter

    def roi(self, size: tuple[int, int]) -> tuple[int, int, int, int]:
        """(x, y, w, h) box of twice the blob's length about its centre, clipped to ``size``."""
        h = max(self.length, 4.0)
        x0, y0 = max(int(self.centre[0] - h), 0), max(int(self.centre[1] - h), 0)
        x1, y1 = min(int(self.centre[0] + h) + 1, size[0]), min(int(self.centre[1] + h) + 1, size[1])
        return x0, y0, max(x1 - x0, 0), max(y1 - y0, 0)


def to_grey(img: np.ndarray) -> np.ndarray:
    """(H, W) uint8 grey image of a grey or BGR frame."""
    return img if img.ndim == 2 else cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)


def median_background(frames: list[np.ndarray]) -> np.ndarray:
    """(H, W) float32 per-pixel median of grey frames (``None`` entries skipped)."""
    stack = [to_grey(f) for f in frames if f is not None]
    if not stack:
        raise CaptureError("no readable frame for the background")
    return np.median(np.stack(stack), axis=0).astype(np.float32)


class BlobDetector:
    """Moving round blobs of one view against its background (see the module docstring).

    Parameters
    ----------
    camera : Camera
        The view's calibrated camera (for the undistorted diameter).
    background : ndarray, shape (H, W)
        Initial background (grey levels), e.g. :func:`median_background`.
    config : BlobConfig, optional
    """

    def __init__(self, camera: Camera, background: np.ndarray, config: BlobConfig | None = None) -> None:
        self.camera = camera
        self.cfg = config or BlobConfig()
        self.background = np.asarray(background, dtype=np.float32).copy()
        self._prev: np.ndarray | None = None
        self._diffs: deque[tuple[np.ndarray, float]] = deque(maxlen=self.cfg.lookback)

    def foreground(self, grey: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
        """(difference float32 (H, W), foreground mask uint8 0/1 (H, W), threshold) of a frame."""
        diff = cv2.absdiff(grey.astype(np.float32), self.background)
        diff = cv2.GaussianBlur(diff, (3, 3), 0)
        noise = 1.4826 * float(np.median(diff[::4, ::4]))
        thr = max(self.cfg.k_sigma * noise, self.cfg.min_contrast)
        mask = (diff > thr).astype(np.uint8)
        mask = cv2.morphologyEx(mask, cv2.MORPH_OPEN, np.ones((3, 3), np.uint8))
        return diff, mask, thr

    def detect(self, img: np.ndarray | None) -> list[Blob]:
        """Round moving blobs of one frame, best first (empty for an unreadable frame).

        The frame also becomes the previous frame of the motion test and updates the background.
        """
        if img is None:
            return []
        grey = to_grey(img)
        if grey.shape != self.background.shape:
            raise CaptureError(f"frame is {grey.shape[1]}x{grey.shape[0]} but the background is "
                               f"{self.background.shape[1]}x{self.background.shape[0]}")
        diff, mask, thr = self.foreground(grey)
        moved = None if self._prev is None else cv2.absdiff(grey, self._prev) > thr
        blobs = self._candidates(diff, mask, thr, moved)
        self._prev = grey
        self._diffs.append((diff, thr))
        self.update_background(grey, mask)
        return blobs

    def find_near(self, centre: np.ndarray, diameter: float, tol: float = 1.0, age: int = 0) -> Blob | None:
        """The ball near a predicted position in the last detected frame, when the blob search
        missed it (e.g. it touches a moving person, so its foreground is not round).

        ``cv2.HoughCircles`` on the difference image in a box of ``diameter + 2 tol diameter``
        about ``centre`` finds circles of 0.7..1.3 x the expected radius; the one nearest the
        prediction (within ``tol`` diameters) is refined like any blob, or kept as it is when the
        refinement finds no outline (the stereo and track gates still apply to it).

        Parameters
        ----------
        centre : ndarray, shape (2,)
            Predicted centre (distorted px).
        diameter : float
            Expected apparent diameter (px).
        tol : float
            Largest distance of the circle's centre from ``centre``, in diameters.
        age : int
            0: the last frame given to :meth:`detect`; k: k frames before it (< ``lookback``).

        Returns
        -------
        Blob or None
        """
        if age >= len(self._diffs) or not (diameter > 3 and np.all(np.isfinite(centre))):
            return None
        diff, thr = self._diffs[-1 - age]
        h, w = diff.shape
        half = int(np.ceil(diameter * (0.5 + tol))) + 2
        cx, cy = round(float(centre[0])), round(float(centre[1]))
        x0, y0, x1, y1 = max(cx - half, 0), max(cy - half, 0), min(cx + half + 1, w), min(cy + half + 1, h)
        if x1 - x0 < 8 or y1 - y0 < 8:
            return None
        roi = cv2.normalize(diff[y0:y1, x0:x1], None, 0, 255, cv2.NORM_MINMAX).astype(np.uint8)
        r = 0.5 * diameter
        circles = cv2.HoughCircles(roi, cv2.HOUGH_GRADIENT, dp=1, minDist=max(r, 2.0), param1=80,
                                   param2=max(6.0, 0.5 * r), minRadius=max(int(0.7 * r), 2),
                                   maxRadius=int(np.ceil(1.3 * r)))
        if circles is None:
            return None
        c = circles[0]
        d = np.hypot(c[:, 0] + x0 - centre[0], c[:, 1] + y0 - centre[1])
        k = int(np.argmin(d))
        if d[k] > tol * diameter:
            return None
        ux, uy, ur = float(c[k, 0] + x0), float(c[k, 1] + y0), float(c[k, 2])
        if ux - ur <= 0 or uy - ur <= 0 or ux + ur >= w - 1 or uy + ur >= h - 1:
            return None
        und = cv2.undistortPoints(np.array([[[ux - ur, uy], [ux + ur, uy]]]), self.camera.K, self.camera.dist,
                                  P=self.camera.K).reshape(2, 2)
        seed = Blob(centre=np.array([ux, uy]), diameter=float(np.linalg.norm(und[1] - und[0])),
                    length=2 * ur, area=np.pi * ur * ur, circularity=1.0, contrast=0.0, score=0.5)
        # the half-contrast outline when the rays allow it (not where the ball lies over a textured
        # moving person), else the Hough circle itself
        return self._polar_refine(diff, seed, thr)

    def update_background(self, grey: np.ndarray, mask: np.ndarray) -> None:
        """Blend the frame into the background outside the (dilated) foreground."""
        if self.cfg.bg_rate <= 0:
            return
        keep = cv2.dilate(mask, np.ones((9, 9), np.uint8)) == 0
        cv2.accumulateWeighted(grey.astype(np.float32), self.background, self.cfg.bg_rate,
                               mask=keep.astype(np.uint8))

    def _candidates(self, diff: np.ndarray, mask: np.ndarray, thr: float, moved: np.ndarray | None
                    ) -> list[Blob]:
        cfg = self.cfg
        h, w = mask.shape
        max_area = cfg.max_area_fraction * h * w
        contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
        out: list[Blob] = []
        for c in contours:
            a = cv2.contourArea(c)
            if not cfg.min_area <= a <= max_area:
                continue
            x, y, bw, bh = cv2.boundingRect(c)
            if x <= 0 or y <= 0 or x + bw >= w or y + bh >= h:
                continue                      # cut by the image border: centre and size unknown
            per = cv2.arcLength(c, True)
            circ = 4.0 * math.pi * a / (per * per) if per > 0 else 0.0
            if circ < cfg.min_circularity:
                continue
            if moved is not None:
                inside = np.zeros((bh, bw), np.uint8)
                cv2.drawContours(inside, [c - np.array([x, y])], -1, 1, -1)
                share = float(np.count_nonzero(moved[y:y + bh, x:x + bw] & (inside > 0))) / max(
                    float(np.count_nonzero(inside)), 1.0)
                if share < cfg.min_motion:
                    continue
            blob = self._refine(diff, mask, c, circ, thr)
            if blob is not None:
                out.append(blob)
        out.sort(key=lambda b: -b.score)
        return out[:cfg.max_blobs]

    def _refine(self, diff: np.ndarray, mask: np.ndarray, contour: np.ndarray, circ: float, thr: float
                ) -> Blob | None:
        """The blob's outline at Otsu's threshold of the smoothed difference around ``contour``, or
        the detection outline itself when that is rounder (a ball half on a bright, half on a dark
        background keeps only its high-contrast half at Otsu's level); an ellipse fitted to it."""
        x, y, bw, bh = cv2.boundingRect(contour)
        pad = max(bw, bh) // 2 + 3
        h, w = diff.shape
        x0, y0, x1, y1 = max(x - pad, 0), max(y - pad, 0), min(x + bw + pad, w), min(y + bh + pad, h)
        roi = cv2.GaussianBlur(diff[y0:y1, x0:x1], (3, 3), 0)
        roi8 = cv2.normalize(roi, None, 0, 255, cv2.NORM_MINMAX).astype(np.uint8)
        _, m = cv2.threshold(roi8, 0, 255, cv2.THRESH_BINARY + cv2.THRESH_OTSU)
        contours, _ = cv2.findContours(m, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
        centre = (x + 0.5 * bw - x0, y + 0.5 * bh - y0)
        hits = [k for k in contours if cv2.pointPolygonTest(k, centre, False) >= 0]
        options = [contour - np.array([x0, y0])]
        if hits or contours:
            options.append(max(hits or contours, key=cv2.contourArea))
        best: Blob | None = None
        for c in options:
            blob = self._ellipse(c, (x0, y0), roi)
            if blob is not None and (best is None or blob.circularity > best.circularity):
                best = blob
        if best is None:
            return None
        for _ in range(self.cfg.refine_passes):
            nxt = self._polar_refine(diff, best, thr)
            if nxt is best:
                break
            best = nxt
        return best

    def _polar_refine(self, diff: np.ndarray, blob: Blob, thr: float) -> Blob:
        """Sub-pixel outline at half the *local* contrast along rays from the centre.

        ``cv2.warpPolar`` resamples the difference image about the centre (one row per direction);
        along each ray the edge is where the profile falls below half way between the blob's rim
        plateau on that ray (the highest value within max(3 px, 0.35 r) inside the point where
        the ray leaves the foreground, i.e. inside the blurred edge) and the background beyond
        it (rays with less contrast than half the detection threshold are skipped), so a ball that
        is half on a bright and half on a dark background gets its whole outline, and a shaded
        ball is measured at its rim, not at half its highlight. Rays without enough contrast, or
        whose edge is an outlier (a touching person), are dropped; the ellipse is fitted to the
        remaining edge points (undistorted). The outline of ``blob`` is kept when fewer than half
        the rays give an edge.
        """
        n_theta = 64
        r0 = max(0.5 * blob.length, 2.0)
        rmax = 2.0 * r0 + 3.0
        n_r = max(int(np.ceil(rmax * 4)), 16)
        centre = (float(blob.centre[0]), float(blob.centre[1]))
        polar = cv2.warpPolar(diff, (n_r, n_theta), centre, rmax, cv2.INTER_LINEAR + cv2.WARP_POLAR_LINEAR)
        rr = np.arange(n_r) * (rmax / n_r)
        inner = rr <= r0
        outer = polar[:, rr >= 1.5 * r0]
        bg = np.median(outer, axis=1) if outer.shape[1] else np.zeros(n_theta)
        cols = np.arange(n_r)[None, :]
        # where each ray leaves the foreground (first sample below the detection threshold beyond
        # its brightest point near the centre) ...
        start = np.argmax(polar[:, inner], axis=1)
        exits = (polar < thr) & (cols > start[:, None])
        e1 = np.argmax(exits, axis=1)
        ok = exits[np.arange(n_theta), e1] & (e1 > 0)
        # ... the plateau just inside that exit (the contrast of the ball's rim on this ray, which
        # may be low on one side and high on the other) and the half-way level to the background
        w = max(2, round(max(3.0, 0.35 * r0) * n_r / rmax))
        band = (cols >= (e1 - w)[:, None]) & (cols < e1[:, None]) & (cols > start[:, None] - 1)
        plateau = np.where(band, polar, -np.inf).max(axis=1)
        half = 0.5 * (plateau + bg)
        ok &= plateau - bg > 0.5 * thr
        below = (polar < half[:, None]) & (cols >= (e1 - w)[:, None]) & (cols > start[:, None])
        first = np.argmax(below, axis=1)
        ok &= below[np.arange(n_theta), first] & (first > 0)
        if np.count_nonzero(ok) < n_theta // 2:
            return blob
        i = np.arange(n_theta)[ok]
        j = first[ok]
        a, b = polar[i, j - 1], polar[i, j]
        frac = np.clip((a - half[ok]) / np.maximum(a - b, 1e-6), 0.0, 1.0)
        radius = rr[j - 1] + frac * (rmax / n_r)
        med = float(np.median(radius))
        keep = np.abs(radius - med) <= max(0.25 * med, 1.0)
        if np.count_nonzero(keep) < n_theta // 2:
            return blob
        # a lit sphere's shaded limb fades into the background, so half its contrast lies inside the
        # silhouette there: use the rays whose rim contrast is at least 0.6 x the strong side's
        con = (plateau - bg)[ok]
        keep &= con >= 0.6 * np.percentile(con[keep], 90)
        if np.count_nonzero(keep) < 6:
            return blob
        ang = 2.0 * np.pi * i[keep] / n_theta
        rk = radius[keep]
        pts = np.column_stack([centre[0] + rk * np.cos(ang), centre[1] + rk * np.sin(ang)])
        und = cv2.undistortPoints(pts.reshape(-1, 1, 2), self.camera.K, self.camera.dist,
                                  P=self.camera.K).reshape(-1, 2)
        if np.count_nonzero(keep) >= 0.85 * n_theta:
            _, (ea, eb), _ = cv2.fitEllipse(und.astype(np.float32))
            (cx, cy), _, _ = cv2.fitEllipse(pts.astype(np.float32))
            minor, major = min(ea, eb), max(ea, eb)
        else:                                     # an arc: a circle (algebraic least squares)
            (cx, cy), _ = _fit_circle(pts)
            _, r_und = _fit_circle(und)
            minor = major = ea = eb = 2.0 * r_und
        if not minor > 0 or major / minor > self.cfg.max_aspect:
            return blob
        return Blob(centre=np.array([cx, cy]), diameter=float(minor), length=float(major),
                    area=float(np.pi * 0.25 * ea * eb), circularity=blob.circularity,
                    contrast=float(np.median(plateau[ok])), score=blob.score)

    def _ellipse(self, c: np.ndarray, offset: tuple[int, int], roi: np.ndarray) -> Blob | None:
        """A :class:`Blob` from an outline in ROI coordinates, or None when it is not round enough."""
        if len(c) < 5:
            return None
        area = float(cv2.contourArea(c))
        per = cv2.arcLength(c, True)
        circ = 4.0 * math.pi * area / (per * per) if per > 0 else 0.0
        (cx, cy), (da, db), _ = cv2.fitEllipse(c)
        pts = (c.reshape(-1, 2) + np.array(offset)).astype(np.float64)
        und = cv2.undistortPoints(pts.reshape(-1, 1, 2), self.camera.K, self.camera.dist, P=self.camera.K)
        _, (ea, eb), _ = cv2.fitEllipse(und.astype(np.float32))
        minor, major = min(ea, eb), max(ea, eb)
        if not minor > 0 or major / minor > self.cfg.max_aspect:
            return None
        fill = area / (math.pi * 0.25 * da * db) if da * db > 0 else 0.0
        if fill < self.cfg.min_fill:
            return None
        inner = np.zeros(roi.shape, np.uint8)
        cv2.drawContours(inner, [c], -1, 255, -1)
        contrast = float(np.median(roi[inner > 0])) if np.any(inner) else 0.0
        return Blob(centre=np.array([cx + offset[0], cy + offset[1]]), diameter=float(minor),
                    length=float(major), area=area, circularity=float(min(circ, 1.0)), contrast=contrast,
                    score=float(min(circ, 1.0) * min(fill, 1.0)))


def _fit_circle(pts: np.ndarray) -> tuple[tuple[float, float], float]:
    """Least-squares circle through (N, 2) points (Kasa's algebraic fit): (centre, radius)."""
    x, y = pts[:, 0], pts[:, 1]
    a = np.column_stack([x, y, np.ones_like(x)])
    (c0, c1, c2), *_ = np.linalg.lstsq(a, x * x + y * y, rcond=None)
    cx, cy = 0.5 * c0, 0.5 * c1
    return (float(cx), float(cy)), float(np.sqrt(max(c2 + cx * cx + cy * cy, 0.0)))
