"""Stereo tracking of a thrown ball (a small, fast, round moving blob) from two static cameras.

The hand tracker (:mod:`capture.stereo_tracking`) follows one deformable blob with CamShift; a
ball is different: small, fast (tens of pixels per frame), growing as it approaches, blurred
along its path, and the only round thing that moves fast through the scene while a pitcher, a
catcher or other people also move. Steps:

1. **Background** of each view: the median of the first ``blob.bg_frames`` pairs (held in memory
   only until then), then the moving round blobs of each frame (:class:`capture.motion_blob.BlobDetector`).
2. **Stereo pairs** of blobs (:func:`stereo_pairs`): epipolar distance within
   ``3 sigma + 0.5 r`` (sigma the rig's RMS, r the blob radius; a blurred blob's centre is less
   certain than a palm's, hence 0.5 instead of the hand's 0.2), both depths positive, and the two
   apparent diameters consistent with the two depths (d_L / d_R = (f_L / Z_L) / (f_R / Z_R) within
   ``max_size_ratio``). This compares the two views with each other; the ball's known size is
   *not* used, so the size-based depth check (:mod:`capture.size_depth`) stays independent.
3. **Tracks** (:class:`_Track`): pairs are linked frame to frame (Hungarian assignment,
   ``scipy.optimize.linear_sum_assignment``) to a constant-velocity prediction in both views,
   gated by the ball's diameter and its speed; a track survives ``max_miss`` frames without a
   pair.
4. **Selection**: tracks of at least ``min_track`` pairs whose 3-D travel is at least
   ``min_travel`` ball diameters (a person's slowly moving head or hand does not qualify),
   longest first, without overlap in time. Their pairs are the ``TRACKED`` rows.

Per-frame memory is a few blobs' numbers, so the whole recording streams. The output
:class:`~trajsig.signature.Trajectory` has the hand tracker's columns plus ``diameter_left`` and
``diameter_right`` (undistorted px; NaN where not tracked).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import linear_sum_assignment
from trajsig.calibration.projection import project_stereo, to_right, undistort_pixels
from trajsig.calibration.rig import StereoRig
from trajsig.calibration.triangulate import epipolar_errors, triangulate
from trajsig.capture.errors import CaptureError
from trajsig.capture.gating import DEFAULT_RIG_RMS_PX
from trajsig.capture.motion_blob import Blob, BlobConfig, BlobDetector, median_background
from trajsig.capture.records import FrameRecord, RecordTable
from trajsig.capture.sources import StereoFrame, StereoSource
from trajsig.capture.status import TrackStatus
from trajsig.capture.stereo_tracking import TrackingResult, records_to_trajectory
from trajsig.capture.tracker_types import Observation
from trajsig.signature.trajectory import Trajectory

__all__ = ["BallConfig", "StereoBlob", "ball_gate_px", "stereo_pairs", "track_ball"]

FrameCallback = Callable[[StereoFrame, Observation, Observation, int], None]


@dataclass(frozen=True)
class BallConfig:
    """Ball tracking parameters.

    Attributes:
        blob: per-view moving-blob detection.
        epipolar_tol_px: fixed epipolar tolerance (undistorted px); None = ``3 sigma + shape_fraction r``.
        shape_fraction: share of the blob radius allowed as view-to-view centre disagreement.
        max_size_ratio: largest factor between the measured and the depth-implied L/R diameter ratio.
        gate_diameters, gate_speed: a track accepts a pair within ``gate_diameters`` diameters plus
            ``gate_speed`` x its predicted image motion per frame of the prediction (both views).
        max_jump_fraction: a one-pair track accepts the next pair within this fraction of the image
            width per frame (no velocity known yet).
        max_miss: frames a track survives without a pair.
        min_track: fewest pairs of a selected track.
        min_travel: fewest ball diameters (in 3-D, diameter = Z d / f) a selected track travels.
        refine: refine triangulated points by minimising the reprojection error.
    """

    blob: BlobConfig = field(default_factory=BlobConfig)
    epipolar_tol_px: float | None = None
    shape_fraction: float = 0.5
    max_size_ratio: float = 2.5
    gate_diameters: float = 1.5
    gate_speed: float = 0.5
    max_jump_fraction: float = 0.15
    max_miss: int = 2
    min_track: int = 3
    min_travel: float = 3.0
    refine: bool = True

    def __post_init__(self) -> None:
        if self.epipolar_tol_px is not None and not self.epipolar_tol_px > 0:
            raise CaptureError("epipolar tolerance must be positive")
        if not (self.shape_fraction >= 0 and self.max_size_ratio >= 1 and self.gate_diameters > 0
                and self.gate_speed >= 0 and 0 < self.max_jump_fraction <= 1 and self.max_miss >= 0
                and self.min_track >= 2 and self.min_travel >= 0):
            raise CaptureError("invalid ball-tracking parameters")


@dataclass(frozen=True)
class StereoBlob:
    """A left/right blob pair that may be the ball.

    Attributes:
        left, right: the two views' blobs.
        xyz: (3,) linear triangulation (left camera frame, rig units).
        z_left, z_right: depth along each camera's optical axis (rig units).
        epipolar_px: epipolar distance of the centres (undistorted px).
    """

    left: Blob
    right: Blob
    xyz: np.ndarray
    z_left: float
    z_right: float
    epipolar_px: float

    @property
    def uv4(self) -> np.ndarray:
        """(4,) u_left, v_left, u_right, v_right (distorted px)."""
        return np.concatenate([self.left.centre, self.right.centre])

    @property
    def diameter(self) -> float:
        """Mean apparent diameter of the two views (px)."""
        return 0.5 * (self.left.diameter + self.right.diameter)

    def world_diameter(self, rig: StereoRig) -> float:
        """The blob's size in rig units from the left view: Z d / f."""
        return self.z_left * self.left.diameter / rig.left.fx


def ball_gate_px(rig: StereoRig, radius_px: float, shape_fraction: float = 0.5) -> float:
    """Epipolar tolerance (undistorted px) of a ball pair: ``3 sigma + shape_fraction r``.

    sigma is the rig's stereo RMS (px; 0.5 when unknown) and r the mean blob radius (px).
    """
    sigma = rig.rms if math.isfinite(rig.rms) and rig.rms > 0 else DEFAULT_RIG_RMS_PX
    return float(3.0 * sigma + shape_fraction * max(radius_px, 0.0))


def stereo_pairs(rig: StereoRig, left: list[Blob], right: list[Blob], cfg: BallConfig) -> list[StereoBlob]:
    """Geometrically consistent left/right pairs of blobs (see the module docstring, step 2).

    Parameters
    ----------
    rig : StereoRig
    left, right : list of Blob
        Blobs of one frame pair.
    cfg : BallConfig

    Returns
    -------
    list of StereoBlob
        Every pair that passes the epipolar, depth and size-ratio tests (unordered).
    """
    if not left or not right:
        return []
    ia, ib = np.meshgrid(np.arange(len(left)), np.arange(len(right)), indexing="ij")
    ia, ib = ia.ravel(), ib.ravel()
    uvl = np.array([left[i].centre for i in ia])
    uvr = np.array([right[j].centre for j in ib])
    epi = epipolar_errors(rig, undistort_pixels(rig.left, uvl), undistort_pixels(rig.right, uvr))
    rad = np.array([0.25 * (left[i].diameter + right[j].diameter) for i, j in zip(ia, ib, strict=True)])
    tol = (np.full(rad.shape, cfg.epipolar_tol_px) if cfg.epipolar_tol_px is not None
           else np.array([ball_gate_px(rig, r, cfg.shape_fraction) for r in rad]))
    keep = epi <= tol
    if not np.any(keep):
        return []
    tri = triangulate(rig, uvl[keep], uvr[keep], refine=False)
    xyz = tri.xyz
    zr = to_right(rig, np.nan_to_num(xyz))[:, 2]
    out: list[StereoBlob] = []
    for k, (i, j, e) in enumerate(zip(ia[keep], ib[keep], epi[keep], strict=True)):
        zl = xyz[k, 2]
        if not (np.isfinite(zl) and zl > 0 and zr[k] > 0):
            continue
        expected = (rig.left.fx / zl) / (rig.right.fx / zr[k])
        measured = left[i].diameter / right[j].diameter
        if abs(math.log(measured / expected)) > math.log(cfg.max_size_ratio):
            continue
        out.append(StereoBlob(left[i], right[j], xyz[k].copy(), float(zl), float(zr[k]), float(e)))
    return out


class _Track:
    """A sequence of stereo pairs linked frame to frame (mutable, internal)."""

    def __init__(self, frame: int, pair: StereoBlob) -> None:
        self.frames = [frame]
        self.pairs = [pair]

    @property
    def last(self) -> int:
        return self.frames[-1]

    def predict(self, frame: int, rig: StereoRig) -> tuple[np.ndarray, np.ndarray | None]:
        """(predicted (4,) centres at ``frame``, per-frame image motion (4,) or None).

        With two pairs or more the 3-D point moves on at constant velocity and is projected into
        both views: a ball approaching the camera accelerates in the image (motion ~ 1 / Z^2),
        which a constant image velocity would miss.
        """
        p = self.pairs[-1].uv4
        if len(self.pairs) < 2:
            return p, None
        step = self.frames[-1] - self.frames[-2]
        v = (p - self.pairs[-2].uv4) / step
        x = self.pairs[-1].xyz + (self.pairs[-1].xyz - self.pairs[-2].xyz) * (frame - self.last) / step
        if x[2] > 0 and to_right(rig, x[None])[0, 2] > 0:
            ul, ur = project_stereo(rig, x[None])
            q = np.concatenate([ul[0], ur[0]])
            if np.all(np.isfinite(q)):
                return q, v
        return p + v * (frame - self.last), v

    def gate_cost(self, frame: int, pair: StereoBlob, cfg: BallConfig, rig: StereoRig) -> float:
        """Normalised distance (<= 1 inside the gate) of ``pair`` from the prediction.

        Image gate (both views): ``gate_diameters`` apparent diameters plus ``gate_speed`` x the
        predicted image motion; once a velocity is known also the same gate in 3-D (ball
        diameters Z d / f and the 3-D motion), since a ball flying at the camera moves little in
        the image and a wrong depth does not show there.
        """
        pred, v = self.predict(frame, rig)
        dt = frame - self.last
        d = pair.uv4 - pred
        dist = max(math.hypot(d[0], d[1]), math.hypot(d[2], d[3]))
        diam = max(pair.diameter, self.pairs[-1].diameter)
        if v is None:
            return dist / (cfg.gate_diameters * diam + cfg.max_jump_fraction * rig.left.image_size[0] * dt)
        speed = max(math.hypot(v[0], v[1]), math.hypot(v[2], v[3]))
        cost = dist / (cfg.gate_diameters * diam + cfg.gate_speed * speed * dt)
        x_last = self.pairs[-1].xyz
        v3 = (x_last - self.pairs[-2].xyz) / (self.frames[-1] - self.frames[-2])
        d3 = float(np.linalg.norm(pair.xyz - (x_last + v3 * dt)))
        size = max(pair.world_diameter(rig), self.pairs[-1].world_diameter(rig))
        gate3 = cfg.gate_diameters * size + cfg.gate_speed * float(np.linalg.norm(v3)) * dt
        return max(cost, d3 / gate3)

    def travel(self) -> float:
        """3-D distance between the first and the last pair (rig units)."""
        return float(np.linalg.norm(self.pairs[-1].xyz - self.pairs[0].xyz))


class BallTracker:
    """Streaming ball tracking over the stereo pairs of one recording (see the module docstring).

    Parameters
    ----------
    rig : StereoRig
    config : BallConfig, optional
    """

    def __init__(self, rig: StereoRig, config: BallConfig | None = None) -> None:
        self.rig = rig
        self.cfg = config or BallConfig()
        self.detectors: tuple[BlobDetector, BlobDetector] | None = None
        self.frames: list[tuple[float, int, bool]] = []       # (t, index, readable)
        self.blobs: list[tuple[list[Blob], list[Blob]]] = []
        self._alive: list[_Track] = []
        self._done: list[_Track] = []

    def start(self, first: list[StereoFrame]) -> None:
        """Build both views' backgrounds from the first pairs."""
        bl = median_background([f.left for f in first])
        br = median_background([f.right for f in first])
        self.detectors = (BlobDetector(self.rig.left, bl, self.cfg.blob),
                          BlobDetector(self.rig.right, br, self.cfg.blob))

    def add(self, fr: StereoFrame) -> None:
        """Detect, pair and link one frame pair."""
        if self.detectors is None:
            raise CaptureError("BallTracker.add before start")
        k = len(self.frames)
        readable = fr.left is not None and fr.right is not None
        self.frames.append((fr.t, fr.index, readable))
        bl, br = self.detectors[0].detect(fr.left), self.detectors[1].detect(fr.right)
        self.blobs.append((bl, br))
        self._link(k, stereo_pairs(self.rig, bl, br, self.cfg) if readable else [])
        if readable:
            self._recover(k, bl, br)

    def _link(self, k: int, pairs: list[StereoBlob]) -> None:
        """Assign this frame's pairs to the live tracks (Hungarian, gated); the rest start tracks."""
        cfg = self.cfg
        still = [t for t in self._alive if k - t.last <= cfg.max_miss + 1]
        self._done += [t for t in self._alive if k - t.last > cfg.max_miss + 1]
        used: set[int] = set()
        if still and pairs:
            cost = np.array([[t.gate_cost(k, p, cfg, self.rig) for p in pairs] for t in still])
            rows, cols = linear_sum_assignment(np.minimum(cost, 1e6))
            for r, c in zip(rows, cols, strict=True):
                if cost[r, c] <= 1.0:
                    still[r].frames.append(k)
                    still[r].pairs.append(pairs[c])
                    used.add(int(c))
                    if len(still[r].pairs) == 2:
                        self._extend_back(still[r], k)
        self._alive = still + [_Track(k, p) for c, p in enumerate(pairs) if c not in used]

    def _extend_back(self, t: _Track, k: int) -> None:
        """Extend a track that just got its velocity backwards, frame by frame, while the frames
        are still in the detectors' look-back (a ball entering far away is fainter than the
        detection threshold one frame before it is found)."""
        assert self.detectors is not None
        while True:
            f0 = t.frames[0] - 1
            age = k - f0
            if f0 < 0 or age >= self.cfg.blob.lookback or not self.frames[f0][2]:
                return
            back = _Track(-t.frames[1], t.pairs[1])
            back.frames.append(-t.frames[0])
            back.pairs.append(t.pairs[0])
            pair = self._look_near(back, -f0, self.blobs[f0], age)
            if pair is None:
                return
            t.frames.insert(0, f0)
            t.pairs.insert(0, pair)

    def _look_near(self, t: _Track, k: int, blobs: tuple[list[Blob], list[Blob]], age: int
                   ) -> StereoBlob | None:
        """The ball near track ``t``'s prediction at frame ``k`` (``age`` frames back in the
        detectors): a detected blob near the prediction, else :meth:`BlobDetector.find_near`."""
        assert self.detectors is not None
        pred, _ = t.predict(k, self.rig)
        last, prev = t.pairs[-1], t.pairs[-2]
        step = t.frames[-1] - t.frames[-2]
        z_pred = last.z_left + (last.z_left - prev.z_left) * (k - t.frames[-1]) / step
        if not z_pred > 0:
            return None
        grow = last.z_left / z_pred
        views: list[Blob | None] = []
        for v in (0, 1):
            b_last = last.left if v == 0 else last.right
            c = pred[2 * v:2 * v + 2]
            reach = self.cfg.gate_diameters * b_last.diameter
            near = [b for b in blobs[v] if np.hypot(*(b.centre - c)) <= reach]
            views.append(near[0] if near else self.detectors[v].find_near(c, b_last.diameter * grow, age=age))
        if views[0] is None or views[1] is None:
            return None
        pairs = stereo_pairs(self.rig, [views[0]], [views[1]], self.cfg)
        if pairs and t.gate_cost(k, pairs[0], self.cfg, self.rig) <= 1.0:
            return pairs[0]
        return None

    def _recover(self, k: int, bl: list[Blob], br: list[Blob]) -> None:
        """Look again, near its prediction, for the ball of a track that got no pair in this frame
        (:meth:`capture.motion_blob.BlobDetector.find_near`, e.g. the ball passing a person's
        head merges with its foreground); a recovered pair passes the same gates as any."""
        for t in self._alive:
            if t.last != k - 1 or len(t.pairs) < 2:
                continue
            pair = self._look_near(t, k, (bl, br), 0)
            if pair is not None:
                t.frames.append(k)
                t.pairs.append(pair)

    def selected(self) -> dict[int, StereoBlob]:
        """The ball's pairs, frame position (0-based, in the order added) -> pair.

        Tracks of at least ``min_track`` pairs that travel at least ``min_travel`` ball diameters,
        longest first; a later track gives up the frames an earlier one has (two tracks of one
        ball can share a frame where it was recovered) and is kept if ``min_track`` remain.
        """
        cfg = self.cfg
        cands = []
        for t in self._done + self._alive:
            if len(t.pairs) < cfg.min_track:
                continue
            size = float(np.median([p.world_diameter(self.rig) for p in t.pairs]))
            if t.travel() >= cfg.min_travel * size:
                cands.append(t)
        cands.sort(key=lambda t: (-len(t.pairs), t.frames[0]))
        chosen: dict[int, StereoBlob] = {}
        for t in cands:
            free = {k: p for k, p in zip(t.frames, t.pairs, strict=True) if k not in chosen}
            if len(free) >= cfg.min_track:
                chosen.update(free)
        return chosen

    def assignment(self) -> dict[int, StereoBlob]:
        """Frame position (0-based, in the order added) -> the ball's stereo pair."""
        return self.selected()

    def result(self, n_unreadable: int) -> TrackingResult:
        """Triangulate the ball's pairs into a :class:`TrackingResult` (one row per frame pair)."""
        ball = self.assignment()
        rec = RecordTable()
        dl = np.full(len(self.frames), np.nan)
        dr = np.full(len(self.frames), np.nan)
        for k, (t, idx, readable) in enumerate(self.frames):
            ol, orr = observations(ball.get(k))
            status = TrackStatus.TRACKED if k in ball else (
                TrackStatus.LOST_BOTH if readable else TrackStatus.UNREADABLE)
            if k in ball:
                dl[k], dr[k] = ball[k].left.diameter, ball[k].right.diameter
            rec.add(FrameRecord(t=t, frame=idx, u_left=ol.centre[0], v_left=ol.centre[1],
                                u_right=orr.centre[0], v_right=orr.centre[1], conf_left=ol.confidence,
                                conf_right=orr.confidence, area_left=ol.area, area_right=orr.area,
                                radius_left=ol.radius, radius_right=orr.radius, status=status))
        traj = records_to_trajectory(rec, self.rig, self.cfg.refine)
        cols = {**traj.columns, "diameter_left": dl, "diameter_right": dr}
        traj = Trajectory(traj.t, traj.xyz, cols)
        first = min(ball) if ball else 0
        rois = ((0, 0, 0, 0), (0, 0, 0, 0))
        if ball:
            rois = (ball[first].left.roi(self.rig.left.image_size),
                    ball[first].right.roi(self.rig.right.image_size))
        return TrackingResult(trajectory=traj, init_frame=int(self.frames[first][1]) if ball else 0,
                              init_rois=rois, n_frames=len(self.frames), n_unreadable=n_unreadable)


_NAN2 = np.full(2, np.nan)


def observations(pair: StereoBlob | None) -> tuple[Observation, Observation]:
    """Per-view :class:`Observation` of a ball pair (lost observations for None)."""
    if pair is None:
        lost = Observation(_NAN2, _NAN2, None, None, 0.0, float("nan"), True, (0, 0, 0, 0))
        return lost, lost
    out = []
    for b in (pair.left, pair.right):
        box = ((float(b.centre[0]), float(b.centre[1])), (b.diameter, b.diameter), 0.0)
        out.append(Observation(b.centre.copy(), b.centre.copy(), None, box, b.score, b.area, False,
                               (0, 0, 0, 0), b.radius))
    return out[0], out[1]


def _check_size(rig: StereoRig, source: StereoSource, fr: StereoFrame) -> None:
    for view, img, cam, src in (("left", fr.left, rig.left, source.left), ("right", fr.right, rig.right,
                                                                             source.right)):
        if img is not None and (img.shape[1], img.shape[0]) != tuple(cam.image_size):
            raise CaptureError(f"{view} stream {src.name} has {img.shape[1]}x{img.shape[0]} frames but the "
                               f"rig's {view} camera is {cam.image_size[0]}x{cam.image_size[1]}")


def track_ball(source: StereoSource, rig: StereoRig, config: BallConfig | None = None,
               progress: Callable[[int], None] | None = None,
               on_frame: FrameCallback | None = None) -> TrackingResult:
    """Track a thrown ball in both views of ``source`` and triangulate it.

    Parameters
    ----------
    source : StereoSource
        Synchronised stereo frames from two static cameras.
    rig : StereoRig
        The calibrated rig (its image sizes must match the streams).
    config : BallConfig, optional
    progress : callable, optional
        Called with 1 after each processed pair.
    on_frame : callable, optional
        Called per pair with ``(frame, left obs, right obs, status)`` once the ball's track is
        known (the source is read a second time; debug video).

    Returns
    -------
    TrackingResult
        ``diameter_left`` / ``diameter_right`` columns in its trajectory.

    Raises
    ------
    CaptureError
        Frame sizes differing from the rig, no readable frame, fewer pairs than the background needs.
    """
    cfg = config or BallConfig()
    trk = BallTracker(rig, cfg)
    head: list[StereoFrame] = []
    n_bad = 0
    it: Iterator[StereoFrame] = iter(source)
    for fr in it:
        _check_size(rig, source, fr)
        head.append(fr)
        if len(head) >= cfg.blob.bg_frames:
            break
    readable = [f for f in head if f.left is not None and f.right is not None]
    if len(readable) < 3:
        raise CaptureError(f"need at least 3 readable frame pairs for the background, got {len(readable)}")
    trk.start(readable)

    def feed(fr: StereoFrame) -> None:
        nonlocal n_bad
        n_bad += fr.left is None or fr.right is None
        trk.add(fr)
        if progress is not None:
            progress(1)

    for fr in head:
        feed(fr)
    head.clear()
    for fr in it:
        _check_size(rig, source, fr)
        feed(fr)
    res = trk.result(n_bad)
    if on_frame is not None:
        ball = trk.assignment()
        status = res.trajectory.columns["status"]
        for k, fr in enumerate(source):
            if k >= len(status):
                break
            ol, orr = observations(ball.get(k))
            on_frame(fr, ol, orr, int(status[k]))
    return res
