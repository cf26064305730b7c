"""All Rerun logging of a trajsig run (rerun-sdk 0.46.x; recordings open in rerun 0.46).

One :class:`RunLogger` writes one ``.rrd`` recording. The entity layout is a contract that the
tests and the default blueprint rely on (world frame = left camera frame, OpenCV RDF axes):

================================  =================================================================
entity                            content
================================  =================================================================
``world``                         ``ViewCoordinates`` RDF (static)
``world/cam_left``, ``…_right``   ``Transform3D`` (right: child-from-parent R, T) + ``Pinhole``
``world/cam_*/image``             ``EncodedImage`` (JPEG) per frame
``world/cam_*/image/window``      ``Boxes2D`` tracked CamShift window per frame (cleared when lost)
``world/cam_*/image/centre``      ``Points2D`` tracked centre per frame (cleared when lost)
``world/trajectory/tracked``      ``LineStrips3D`` growing over time, split at lost samples
``world/trajectory/tracked/head`` ``Points3D`` current sample per frame (cleared when lost)
``world/trajectory/smoothed``     ``LineStrips3D`` growing over time
``world/reproduction/<name>``     ``LineStrips3D`` one entity per reproduction variant (static)
``world/reproduction/<name>/label`` ``Points3D`` the variant's name at its own point of the path
``world/frenet/{T,N,B}``          ``Arrows3D`` sub-sampled Frenet frames along the path (static)
``world/frenet/head/{T,N,B}``     ``Arrows3D`` moving Frenet frame at the current sample
``world/dtw/<name>/…``            ``LineStrips3D`` original, offset reproduction and warping lines
``signature/<channel>/<name>``    ``Scalars`` κ, κ_s, τ, τ_s, speed over ``frame``/``time``
``errors/<column>``               ``Scalars`` per-sample reprojection / epipolar error (px)
``report``                        ``TextDocument`` (markdown summary of report.json)
================================  =================================================================

A signature channel with standard errors also gets ``signature/<channel>/<name>_band``
(``Scalars``, two series: value ± 2 se).

Timelines: ``frame`` (sequence, source frame index) and ``time`` (duration, seconds).
"""

from __future__ import annotations

import math
import os
import uuid
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from trajsig.calibration.rig import Camera, StereoRig
from trajsig.signature.gaps import true_runs
from trajsig.signature.signature_type import Signature
from trajsig.signature.trajectory import Trajectory

APP_ID = "trajsig"
VIEWS = ("left", "right")
SIGNATURE_CHANNELS = ("kappa", "kappa_s", "tau", "tau_s", "speed")
CHANNEL_LABELS = {"kappa": "κ (1/L)", "kappa_s": "κ_s (1/L²)", "tau": "τ (1/L)",
                  "tau_s": "τ_s (1/L²)", "speed": "speed (L/s)"}
ERROR_COLUMNS = ("reproj_err_px", "epipolar_err_px")

# Colours (RGB): tracked, smoothed, then a palette for reproduction variants (Tableau 10).
TRACKED_COLOR = (230, 230, 230)
SMOOTHED_COLOR = (255, 160, 40)
FRAME_COLORS = {"T": (230, 60, 60), "N": (60, 200, 60), "B": (70, 110, 255)}
PALETTE = ((31, 119, 180), (44, 160, 44), (214, 39, 40), (148, 103, 189), (23, 190, 207),
           (227, 119, 194), (188, 189, 34), (140, 86, 75), (127, 127, 127))
PALETTE_NAMES = ("blue", "green", "red", "purple", "cyan", "pink", "olive", "brown", "grey")


def camera_entity(view: str) -> str:
    """Entity of camera ``view`` ('left' or 'right')."""
    return f"world/cam_{view}"


def variant_color(index: int) -> tuple[int, int, int]:
    """Colour of the ``index``-th reproduction variant."""
    return PALETTE[index % len(PALETTE)]


@dataclass(frozen=True, eq=False)
class ViewTrack:
    """Per-frame 2-D track of one view, as logged over the images.

    Attributes:
        frame: (N,) source frame indices.
        centre: (N, 2) tracked centre in raw image pixels; NaN rows where lost.
        window: (N, 4) tracked window ``x, y, w, h`` in pixels; NaN rows where lost.
    """

    frame: np.ndarray
    centre: np.ndarray
    window: np.ndarray

    def __post_init__(self) -> None:
        f = np.asarray(self.frame, dtype=np.int64).reshape(-1)
        c = np.asarray(self.centre, dtype=np.float64).reshape(-1, 2)
        w = np.asarray(self.window, dtype=np.float64).reshape(-1, 4)
        if not (f.shape[0] == c.shape[0] == w.shape[0]):
            raise ValueError(f"view track has {f.shape[0]} frames, {c.shape[0]} centres, "
                             f"{w.shape[0]} windows")
        for name, a in (("frame", f), ("centre", c), ("window", w)):
            a.setflags(write=False)
            object.__setattr__(self, name, a)

    def row(self, frame: int) -> int | None:
        """Index of ``frame`` in this track, or None."""
        k = int(np.searchsorted(self.frame, frame))
        return k if k < self.frame.shape[0] and self.frame[k] == frame else None

    def at(self, frame: int) -> tuple[np.ndarray, np.ndarray | None]:
        """(centre (2,), window (4,) or None) at ``frame``; NaN centre when absent or lost."""
        k = self.row(frame)
        if k is None:
            return np.full(2, np.nan), None
        return self.centre[k], self.window[k]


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


def default_blueprint(variants: Sequence[str] = (), channels: Sequence[str] = SIGNATURE_CHANNELS, *,
                      ranges: Mapping[str, tuple[float, float] | None] | None = None,
                      eye: tuple[Sequence[float], Sequence[float]] | None = None,
                      with_cameras: bool = True, fps: float | None = None) -> rrb.Blueprint:
    """The saved layout, legible in a 1600×1000 window: on the left both camera views above the
    3-D view (tabs: trajectories, DTW warping of the primary variant); on the right the signature
    plots and the per-frame tracking errors in a two-column grid (another tab: the report).

    ``variants``: reproduction variant names, the first is the primary one (its re-described
    signature is plotted with the tracked one). ``ranges``: y range per channel (robust, so
    that a few huge values near stops do not flatten the plots). ``eye``: (position, target) of
    the 3-D camera in the world frame. ``fps``: playback rate of the ``frame`` timeline. The
    plots have no legend over the data: their titles say which colour is which.
    """
    primary = variants[0] if variants else None
    images = [camera_entity(v) + "/image/**" for v in VIEWS]
    eye_ctl = None
    if eye is not None:
        eye_ctl = rrb.EyeControls3D(position=list(eye[0]), look_target=list(eye[1]), eye_up=[0.0, -1.0, 0.0])
    view3d = rrb.Spatial3DView(
        origin="world", name="3-D trajectory (left-camera frame)",
        contents=["+ /world/**", *[f"- /{p}" for p in images], "- /world/dtw/**"],
        eye_controls=eye_ctl,
    )
    tabs3d: list[Any] = [view3d]
    if primary is not None:
        tabs3d.append(rrb.Spatial3DView(origin="world", name=f"DTW warping ({primary})",
                                        contents=[f"+ /world/dtw/{primary}/**"], eye_controls=eye_ctl))
    legend = rrb.PlotLegend(visible=False)
    key = f" · orange tracked, {PALETTE_NAMES[0]} {primary}" if primary else ""
    plots = []
    for c in channels:
        rng = None if ranges is None else ranges.get(c)
        contents = [f"+ /signature/{c}/tracked"] + ([f"+ /signature/{c}/{primary}"] if primary else [])
        plots.append(rrb.TimeSeriesView(
            origin=f"signature/{c}", name=CHANNEL_LABELS.get(c, c) + key, contents=contents,
            plot_legend=legend,
            axis_y=None if rng is None else rrb.ScalarAxis(range=rng, zoom_lock=False)))
    errors = rrb.TimeSeriesView(origin="errors", plot_legend=legend,
                                name="error (px) · blue reproj., green epipolar")
    report = rrb.TextDocumentView(origin="report", name="report")
    # two columns of plots: each tall enough for several labelled y ticks
    right = rrb.Tabs(rrb.Grid(*plots, errors, grid_columns=2, name="signature and tracking errors"),
                     report, active_tab=0)
    if with_cameras:
        cams = [rrb.Spatial2DView(origin=camera_entity(v), name=f"{v} camera",
                                  contents=["$origin/**", "+ /world/trajectory/tracked"])
                for v in VIEWS]
        left: Any = rrb.Vertical(rrb.Horizontal(*cams), rrb.Tabs(*tabs3d, active_tab=0), row_shares=[2, 3])
    else:
        left = rrb.Tabs(*tabs3d, active_tab=0)
    root = rrb.Horizontal(left, right, column_shares=[11, 9])
    return rrb.Blueprint(root, rrb.TimePanel(timeline="frame", state="collapsed", fps=fps),
                         rrb.SelectionPanel(state="collapsed"), rrb.BlueprintPanel(state="collapsed"),
                         collapse_panels=False)


HALF_FOV_DEG = 32.0
LABEL_PUSH = 1.6


def eye_for(traj: Trajectory,
            cameras: Sequence[Sequence[float]] = ()) -> tuple[list[float], list[float]] | None:
    """(position, target) of a 3-D eye that frames the trajectory and the cameras together.

    The eye looks at the path's centre from behind the cameras, above and to the left (world
    frame = left camera, x right, y down, z forward), as close as it can while both camera
    centres and the whole path stay in view. None without valid samples.
    """
    ok = traj.valid
    if not np.any(ok):
        return None
    pts = np.asarray(traj.xyz)[ok]
    c = pts.mean(axis=0)
    cams = np.asarray(cameras, dtype=np.float64).reshape(-1, 3)
    if cams.shape[0] == 0:
        cams = np.zeros((1, 3))
    direction = np.array([-0.25, -0.4, -1.0])  # behind the cameras, above and to the left
    direction /= np.linalg.norm(direction)
    # The closest eye on that line from the path's centre that has every camera centre and path
    # sample within HALF_FOV_DEG of its axis (the viewer's field of view is about 2 × 30°).
    target = c
    pts_all = np.vstack([pts, cams])
    span = max(float(np.linalg.norm(np.ptp(pts_all, axis=0))), 1e-3)
    position = target + 3.0 * span * direction
    for dist in np.linspace(0.3, 3.0, 55) * span:
        eye = target + dist * direction
        v = pts_all - eye
        cosang = (v @ -direction) / np.maximum(np.linalg.norm(v, axis=1), 1e-12)
        if np.all(cosang >= math.cos(math.radians(HALF_FOV_DEG))):
            position = eye
            break
    return position.tolist(), target.tolist()


def blueprint_for(sig: Signature, traj: Trajectory, variants: Sequence[str],
                  cameras: Sequence[Sequence[float]] = (), fps: float | None = None) -> rrb.Blueprint:
    """The default blueprint with plot ranges from ``sig`` and a 3-D eye framing ``traj`` and the
    ``cameras`` (their centres in the world frame, e.g. :attr:`RunLogger.camera_centres`)."""
    # Ranges from the interior samples: edge (shifted-window) and stop samples are the noisy ones.
    inner = np.ones(len(sig), dtype=bool)
    for flag in ("edge", "stop"):
        if flag in sig.flags:
            inner &= ~np.asarray(sig.flags[flag])
    if np.count_nonzero(inner) < 5:
        inner[:] = True
    ranges = {ch: robust_range(np.asarray(getattr(sig, ch))[inner]) for ch in SIGNATURE_CHANNELS
              if getattr(sig, ch) is not None}
    return default_blueprint(variants, ranges=ranges, eye=eye_for(traj, cameras), fps=fps)


# --------------------------------------------------------------------------------------------
# The logger
# --------------------------------------------------------------------------------------------

@dataclass
class RunLogger:
    """Writes one recording to ``path`` (opened on construction; call :meth:`close` at the end).

    ``image_scale`` resizes the logged camera images (and, consistently, the pinhole
    intrinsics and the 2-D overlays) to keep the file small; ``jpeg_quality`` is the JPEG
    quality (1-100).
    """

    path: str | os.PathLike[str]
    blueprint: rrb.Blueprint | None = None
    image_scale: float = 1.0
    jpeg_quality: int = 80
    recording_name: str | None = None
    rec: rr.RecordingStream = field(init=False, repr=False)
    camera_centres: list[list[float]] = field(init=False, default_factory=list)

    def __post_init__(self) -> None:
        if not (0 < self.image_scale <= 1.0):
            raise ValueError(f"image_scale must be in (0, 1], got {self.image_scale}")
        if not (1 <= int(self.jpeg_quality) <= 100):
            raise ValueError(f"jpeg_quality must be in 1..100, got {self.jpeg_quality}")
        self.rec = rr.RecordingStream(APP_ID, recording_id=uuid.uuid4())
        self.rec.set_log_time_enabled(False)
        self.rec.set_log_tick_enabled(False)
        # Without a blueprint here, send one later (send_blueprint) once the data ranges are known.
        self.rec.save(str(self.path), default_blueprint=self.blueprint)
        if self.recording_name:
            self.rec.send_recording_name(self.recording_name)
        self.rec.log("world", rr.ViewCoordinates.RDF, static=True)
        self._closed = False

    # -- context manager ------------------------------------------------------------------
    def __enter__(self) -> RunLogger:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        """Flush everything to the file and close it."""
        if not self._closed:
            self.rec.flush()
            self.rec.disconnect()
            self._closed = True

    def _set_time(self, frame: int, t: float) -> None:
        self.rec.set_time("frame", sequence=int(frame))
        self.rec.set_time("time", duration=float(t))

    def _columns(self, entity: str, frames: np.ndarray, t: np.ndarray, columns: Any) -> None:
        self.rec.send_columns(
            entity,
            indexes=[rr.TimeColumn("frame", sequence=np.asarray(frames, dtype=np.int64)),
                     rr.TimeColumn("time", duration=np.asarray(t, dtype=np.float64))],
            columns=columns,
        )

    # -- rig and images -------------------------------------------------------------------
    def log_rig(self, rig: StereoRig) -> None:
        """Both cameras (pinholes with their poses in the left-camera world frame); their centres
        are kept in :attr:`camera_centres` (for :func:`blueprint_for`'s eye)."""
        depth = max(0.6 * rig.baseline, 1e-3)  # frusta big enough to see from the eye of eye_for
        R = np.asarray(rig.R, dtype=np.float64)
        right_centre = -R.T @ np.asarray(rig.T, dtype=np.float64).reshape(3)
        self.camera_centres = [[0.0, 0.0, 0.0], right_centre.tolist()]
        for view, cam in (("left", rig.left), ("right", rig.right)):
            ent = camera_entity(view)
            if view == "left":
                tf = rr.Transform3D(translation=[0.0, 0.0, 0.0], mat3x3=np.eye(3))
            else:
                tf = rr.Transform3D(translation=rig.T, mat3x3=rig.R,
                                    relation=rr.TransformRelation.ChildFromParent)
            K, res = scaled_intrinsics(cam, self.image_scale)
            self.rec.log(ent, tf, static=True)
            self.rec.log(ent, rr.Pinhole(image_from_camera=K, resolution=list(res),
                                         camera_xyz=rr.ViewCoordinates.RDF,
                                         image_plane_distance=depth), static=True)

    def log_frame(self, frame: int, t: float, images: Mapping[str, np.ndarray | None],
                  tracks: Mapping[str, ViewTrack] | None = None,
                  overlays: Mapping[str, tuple[np.ndarray, np.ndarray | None]] | None = None) -> None:
        """One stereo frame: JPEG images of each view and its tracked window and centre.

        The 2-D track comes from ``overlays`` (view → (centre (2,), window (x, y, w, h) or None),
        raw pixels, NaN centre = lost) or, for offline logging, from ``tracks`` (view → ViewTrack).
        Lost views get their window and centre cleared, so nothing stale is drawn.
        """
        self._set_time(frame, t)
        s = self.image_scale
        for view in VIEWS:
            img = images.get(view)
            ent = camera_entity(view) + "/image"
            if img is not None:
                self.rec.log(ent, rr.EncodedImage(contents=encode_jpeg(img, self.jpeg_quality, s),
                                                  media_type="image/jpeg"))
            elif view in images:  # an unreadable frame: show nothing rather than the previous one
                self.rec.log(ent, rr.Clear(recursive=False))
            if overlays is not None and view in overlays:
                c, w = overlays[view]
            elif tracks is not None and view in tracks:
                c, w = tracks[view].at(frame)
            else:
                continue
            c = np.asarray(c, dtype=np.float64).reshape(2)
            lost = not np.all(np.isfinite(c))
            w = None if (w is None or lost) else np.asarray(w, dtype=np.float64).reshape(4)
            if w is not None and np.all(np.isfinite(w)):
                # integer window x, y, w, h covers pixels x..x+w-1, i.e. [x, x+w] in Rerun coordinates
                self.rec.log(ent + "/window", rr.Boxes2D(mins=[w[:2] * s], sizes=[w[2:] * s],
                                                         colors=[(255, 220, 0)]))
            else:
                self.rec.log(ent + "/window", rr.Clear(recursive=False))
            if not lost:
                self.rec.log(ent + "/centre", rr.Points2D([viewer_pixels(c, s)], radii=[2.5],
                                                          colors=[(255, 40, 40)]))
            else:
                self.rec.log(ent + "/centre", rr.Clear(recursive=False))

    # -- trajectories ---------------------------------------------------------------------
    def _frames_of(self, traj: Trajectory) -> np.ndarray:
        if "frame" in traj.columns:
            return np.rint(traj.columns["frame"]).astype(np.int64)
        return np.rint(traj.t * rate_of(traj.t)).astype(np.int64)

    def log_growing_trajectory(self, entity: str, traj: Trajectory, color: Sequence[int],
                               radius: float | None = None, head: bool = False,
                               point_budget: int = 4_000_000) -> int:
        """A trajectory that grows over time: at each update frame the path so far, split into
        strips at lost samples; with ``head`` also the current sample at ``entity/head``.

        Returns the number of rows logged on ``entity``.
        """
        xyz = np.asarray(traj.xyz)
        frames = self._frames_of(traj)
        updates = growth_updates(len(traj), point_budget)
        width = radius if radius is not None else max(_arrow_length(xyz, 0.002), 1e-4)
        for k in updates:
            self._set_time(int(frames[k]), float(traj.t[k]))
            strips = split_strips(xyz[: k + 1])
            self.rec.log(entity, rr.LineStrips3D(strips, colors=[color], radii=[width]))
        if head:
            ok = traj.valid
            for k in range(len(traj)):
                self._set_time(int(frames[k]), float(traj.t[k]))
                if ok[k]:
                    self.rec.log(entity + "/head", rr.Points3D([xyz[k]], colors=[color], radii=[3 * width]))
                else:
                    self.rec.log(entity + "/head", rr.Clear(recursive=False))
        return int(updates.size)

    def log_static_trajectory(self, entity: str, traj: Trajectory | np.ndarray, color: Sequence[int],
                              label: str | None = None, radius: float | None = None) -> None:
        """A whole trajectory as one static entity (strips split at lost samples)."""
        xyz = traj.xyz if isinstance(traj, Trajectory) else np.asarray(traj, dtype=np.float64)
        width = radius if radius is not None else max(_arrow_length(xyz, 0.002), 1e-4)
        self.rec.log(entity, rr.LineStrips3D(split_strips(xyz), colors=[color], radii=[width],
                                             labels=None if label is None else [label]), static=True)

    def log_reproductions(self, reproductions: Mapping[str, Trajectory]) -> None:
        """Each reproduction variant as its own colour-coded static entity, and its name as a label
        at ``<entity>/label``: variant i of n beside the sample (i + 0.5)/n along its path, pushed
        out from the path's centre by :data:`LABEL_PUSH`, so that variants retracing the same path
        (faithful, slow, reversed) have their names apart and off the curves."""
        n = max(len(reproductions), 1)
        for i, (name, rep) in enumerate(reproductions.items()):
            ent = f"world/reproduction/{name}"
            self.log_static_trajectory(ent, rep, variant_color(i))
            xyz = np.asarray(rep.xyz, dtype=np.float64)
            ok = np.flatnonzero(np.all(np.isfinite(xyz), axis=1))
            if ok.size:
                k = ok[min(int((i + 0.5) / n * ok.size), ok.size - 1)]
                centre = xyz[ok].mean(axis=0)
                anchor = centre + LABEL_PUSH * (xyz[k] - centre)  # outside the path, not on it
                self.rec.log(ent + "/label", rr.Points3D([anchor], colors=[variant_color(i)],
                                                         radii=[max(_arrow_length(xyz, 0.006), 1e-4)],
                                                         labels=[name], show_labels=True), static=True)

    def log_frenet(self, traj: Trajectory, frames: np.ndarray | None = None, max_frames: int = 40,
                   length_fraction: float = 0.04, moving: bool = True) -> int:
        """Frenet frames along ``traj`` as arrows (sub-sampled), and a moving frame at the head.

        ``frames`` (N, 3, 3), columns [T N B], e.g. the moving frames of a reproduction; default
        :func:`frenet_frames` of the positions. Returns the number of sub-sampled frames drawn.
        """
        xyz = np.asarray(traj.xyz)
        if frames is None:
            frames = frenet_frames(xyz, traj.t)
        frames = np.asarray(frames, dtype=np.float64)
        if frames.shape != (len(traj), 3, 3):
            raise ValueError(f"frames must have shape ({len(traj)}, 3, 3), got {frames.shape}")
        ok = np.all(np.isfinite(frames.reshape(len(traj), 9)), axis=1)
        length = _arrow_length(xyz, length_fraction)
        idx_ok = np.flatnonzero(ok)
        idx = idx_ok[subsample_indices(idx_ok.size, max_frames)]
        for j, axis in enumerate("TNB"):
            self.rec.log(f"world/frenet/{axis}",
                         rr.Arrows3D(origins=xyz[idx], vectors=frames[idx, :, j] * length,
                                     colors=[FRAME_COLORS[axis]]), static=True)
        if moving:
            fr = self._frames_of(traj)
            for k in range(len(traj)):
                self._set_time(int(fr[k]), float(traj.t[k]))
                for j, axis in enumerate("TNB"):
                    ent = f"world/frenet/head/{axis}"
                    if ok[k]:
                        vec = frames[k, :, j] * 2 * length
                        self.rec.log(ent, rr.Arrows3D(origins=[xyz[k]], vectors=[vec],
                                                      colors=[FRAME_COLORS[axis]]))
                    else:
                        self.rec.log(ent, rr.Clear(recursive=False))
        return int(idx.size)

    def log_dtw(self, name: str, original: np.ndarray, reproduction: np.ndarray, path: np.ndarray,
                offset: np.ndarray | None = None, max_lines: int = 60,
                color: Sequence[int] = (200, 200, 200)) -> int:
        """DTW warping lines between an original and a reproduction (paper Figs. 25-28).

        ``original`` (P, 3) and ``reproduction`` (Q, 3) are the positions of the matched signature
        samples; ``path`` (L, 2) holds index pairs (i, j). The reproduction is drawn displaced by
        ``offset`` (default: 1.2 × the original's x extent along +x) so that the lines are visible.
        Returns the number of warping lines drawn.
        """
        a = np.asarray(original, dtype=np.float64)
        b = np.asarray(reproduction, dtype=np.float64)
        p = np.asarray(path, dtype=np.int64).reshape(-1, 2)
        if p.size and (p[:, 0].max() >= a.shape[0] or p[:, 1].max() >= b.shape[0] or p.min() < 0):
            raise ValueError(f"DTW path indexes outside the {a.shape[0]} / {b.shape[0]} samples")
        if offset is None:
            ok = np.all(np.isfinite(a), axis=1)
            ext = float(np.ptp(a[ok, 0])) if np.any(ok) else 1.0
            offset = np.array([1.2 * ext, 0.0, 0.0])
        off = np.asarray(offset, dtype=np.float64).reshape(3)
        b_shown = b + off
        base = f"world/dtw/{name}"
        self.log_static_trajectory(base + "/original", a, TRACKED_COLOR)
        self.log_static_trajectory(base + "/reproduction", b_shown, color)
        sel = p[subsample_indices(p.shape[0], max_lines)]
        segs = np.stack([a[sel[:, 0]], b_shown[sel[:, 1]]], axis=1)
        segs = segs[np.all(np.isfinite(segs.reshape(-1, 6)), axis=1)]
        self.rec.log(base + "/warping", rr.LineStrips3D(list(segs), colors=[(160, 160, 160)],
                                                        radii=[max(_arrow_length(a, 0.0008), 1e-5)]),
                     static=True)
        return int(segs.shape[0])

    # -- time series ----------------------------------------------------------------------
    def log_signature(self, sig: Signature, name: str = "tracked", frames: np.ndarray | None = None,
                      color: Sequence[int] = SMOOTHED_COLOR) -> None:
        """κ, κ_s, τ, τ_s (and speed when known) as time series ``signature/<channel>/<name>``.

        ``frames`` (M,) are the frame numbers of the signature samples (default ``t`` × rate).
        NaN values (undefined, e.g. τ on a straight stretch) are logged as NaN. A channel with
        standard errors also gets its ±2 se band, ``signature/<channel>/<name>_band`` (two series).
        """
        fr = np.rint(sig.t * rate_of(sig.t)).astype(np.int64) if frames is None else np.asarray(frames)
        if fr.shape[0] != len(sig):
            raise ValueError(f"{fr.shape[0]} frame numbers for {len(sig)} signature samples")
        for ch in SIGNATURE_CHANNELS:
            v = getattr(sig, ch)
            if v is None:
                continue
            ent = f"signature/{ch}/{name}"
            # the tracked curve wide and translucent, so that a reproduction on top of it shows
            style = ([(*color[:3], 120)], [4.0]) if name == "tracked" else ([tuple(color[:3])], [1.5])
            self.rec.log(ent, rr.SeriesLines(colors=style[0], names=[f"{ch} {name}"], widths=style[1]),
                         static=True)
            self._columns(ent, fr, sig.t, rr.Scalars.columns(scalars=np.asarray(v, dtype=np.float64)))
            se = getattr(sig, ch + "_se", None)
            if se is not None:  # the ±2 se band: two thin lines in a lighter shade
                light = [int(c + (255 - c) * 0.6) for c in color[:3]]
                self.rec.log(ent + "_band", rr.SeriesLines(
                    colors=[light, light], names=[f"{ch} {name} + 2 se", f"{ch} {name} − 2 se"],
                    widths=[0.75, 0.75]), static=True)
                band = np.column_stack([v + 2.0 * se, v - 2.0 * se]).astype(np.float64)
                self._columns(ent + "_band", fr, sig.t, rr.Scalars.columns(scalars=band))

    def log_error_series(self, traj: Trajectory, columns: Iterable[str] = ERROR_COLUMNS) -> list[str]:
        """Per-sample tracking errors (trajectory columns) as time series ``errors/<column>``."""
        done = []
        fr = self._frames_of(traj)
        for i, col in enumerate(columns):
            if col not in traj.columns:
                continue
            ent = f"errors/{col}"
            self.rec.log(ent, rr.SeriesLines(colors=[variant_color(i)], names=[col]), static=True)
            self._columns(ent, fr, traj.t, rr.Scalars.columns(scalars=np.asarray(traj.columns[col])))
            done.append(col)
        return done

    def send_blueprint(self, blueprint: rrb.Blueprint) -> None:
        """Replace the recording's default (and active) blueprint, e.g. with data-dependent ranges."""
        self.rec.send_blueprint(blueprint, make_active=True, make_default=True)

    def log_report(self, report: Mapping[str, Any]) -> None:
        """The run's figures as a markdown document at ``report``."""
        self.rec.log("report", rr.TextDocument(report_markdown(report), media_type=rr.MediaType.MARKDOWN),
                     static=True)


def report_markdown(report: Mapping[str, Any], depth: int = 0) -> str:
    """A nested mapping as a markdown bullet list (numbers with 4-5 significant digits)."""
    lines = []
    pad = "  " * depth
    for k, v in report.items():
        if isinstance(v, Mapping):
            lines.append(f"{pad}- **{k}**")
            lines.append(report_markdown(v, depth + 1))
        elif isinstance(v, float):
            lines.append(f"{pad}- {k}: {v:.5g}" if math.isfinite(v) else f"{pad}- {k}: n/a")
        elif isinstance(v, list) and len(v) > 12:
            lines.append(f"{pad}- {k}: [{len(v)} values]")
        else:
            lines.append(f"{pad}- {k}: {v}")
    text = "\n".join(line for line in lines if line)
    return ("# trajsig run\n\n" + text) if depth == 0 else text


# --------------------------------------------------------------------------------------------
# Reading a recording back (tests, `trajsig view --summary`)
# --------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class EntitySummary:
    """What a recording holds for one entity (path without the leading '/')."""

    path: str
    components: frozenset[str]          # e.g. {"EncodedImage:blob", "Boxes2D:half_sizes"}
    component_types: frozenset[str]     # e.g. {"rerun.components.Blob"}
    archetypes: frozenset[str]          # e.g. {"EncodedImage", "Boxes2D"}
    rows: int                           # temporal rows (all chunks)
    static_rows: int
    timelines: frozenset[str]


def _data_fields(chunk: Any) -> list[Any]:
    schema = chunk.to_record_batch().schema
    out = []
    for f in schema:
        md = {k.decode(): v.decode() for k, v in (f.metadata or {}).items()}
        if md.get("rerun:kind") == "data":
            out.append((f.name, md))
    return out


def summarize_rrd(path: str | os.PathLike[str]) -> dict[str, EntitySummary]:
    """Entities of the first recording in ``path`` with their components and row counts."""
    from rerun.chunk import RrdReader

    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"{p}: no such recording")
    acc: dict[str, dict[str, Any]] = {}
    for chunk in RrdReader(p).stream():
        key = chunk.entity_path.lstrip("/")
        e = acc.setdefault(key, {"c": set(), "ct": set(), "a": set(), "rows": 0, "static": 0, "tl": set()})
        for name, md in _data_fields(chunk):
            e["c"].add(md.get("rerun:component", name))
            if "rerun:component_type" in md:
                e["ct"].add(md["rerun:component_type"])
            if "rerun:archetype" in md:
                e["a"].add(md["rerun:archetype"].rsplit(".", 1)[-1])
        e["tl"].update(chunk.timeline_names)
        if chunk.is_static:
            e["static"] += chunk.num_rows
        else:
            e["rows"] += chunk.num_rows
    return {k: EntitySummary(k, frozenset(v["c"]), frozenset(v["ct"]), frozenset(v["a"]), v["rows"],
                             v["static"], frozenset(v["tl"])) for k, v in sorted(acc.items())}


def read_component(path: str | os.PathLike[str], entity: str, component: str,
                   timeline: str = "frame") -> tuple[np.ndarray, list[Any]]:
    """Rows of one component of ``entity``: (times on ``timeline`` (R,) int64, values as Python lists).

    Static rows get time -1. Rows are sorted by time.
    """
    from rerun.chunk import RrdReader

    want = "/" + entity.lstrip("/")
    times: list[int] = []
    values: list[Any] = []
    for chunk in RrdReader(Path(path)).stream():
        if chunk.entity_path != want:
            continue
        rb = chunk.to_record_batch()
        if component not in rb.schema.names:
            continue
        col = rb.column(component).to_pylist()
        if chunk.is_static:
            tt = [-1] * len(col)
        else:
            has = timeline in rb.schema.names
            tt = rb.column(timeline).cast("int64").to_pylist() if has else [-1] * len(col)
        for ti, v in zip(tt, col, strict=True):
            if v is not None:
                times.append(int(ti))
                values.append(v)
    order = np.argsort(np.asarray(times, dtype=np.int64), kind="stable")
    return np.asarray(times, dtype=np.int64)[order], [values[i] for i in order]


def blueprint_count(path: str | os.PathLike[str]) -> int:
    """Number of blueprint stores saved in the recording file."""
    from rerun.chunk import RrdReader

    return len(RrdReader(Path(path)).blueprints())


def last_frame(path: str | os.PathLike[str], entity: str | None = None,
               timeline: str = "frame") -> int | None:
    """The last time on ``timeline`` of ``entity`` (default: of any entity) in the recording, or
    None when nothing is on that timeline."""
    from rerun.chunk import RrdReader

    want = None if entity is None else "/" + entity.lstrip("/")
    last: int | None = None
    for chunk in RrdReader(Path(path)).stream():
        if chunk.is_static or (want is not None and chunk.entity_path != want):
            continue
        if timeline not in chunk.timeline_names:
            continue
        col = chunk.to_record_batch().column(timeline).cast("int64").to_pylist()
        vals = [v for v in col if v is not None]
        if vals:
            last = max(vals) if last is None else max(last, max(vals))
    return last
