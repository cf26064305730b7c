"""The :class:`RunLogger`: writes one ``.rrd`` recording of a run."""

from __future__ import annotations

import math
import os
import uuid
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from trajsig.calibration.rig import StereoRig
from trajsig.pipeline.json_types import Json
from trajsig.rerun_log.blueprint import LABEL_PUSH
from trajsig.rerun_log.entities import (
    APP_ID,
    ERROR_COLUMNS,
    FRAME_COLORS,
    SIGNATURE_CHANNELS,
    SMOOTHED_COLOR,
    TRACKED_COLOR,
    VIEWS,
    ViewTrack,
    camera_entity,
    variant_color,
)
from trajsig.rerun_log.helpers import (
    _arrow_length,
    encode_jpeg,
    frenet_frames,
    growth_updates,
    rate_of,
    scaled_intrinsics,
    split_strips,
    subsample_indices,
    viewer_pixels,
)
from trajsig.signature.signature_type import Signature
from trajsig.signature.trajectory import Trajectory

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

    def _columns(self, entity: str, frames: np.ndarray, t: np.ndarray,
                 columns: Iterable[rr.ComponentColumn]) -> None:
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

    def log_report(self, report: Mapping[str, Json]) -> None:
        """The run's figures as a markdown document at ``report``."""
        self.rec.log("report", rr.TextDocument(report_markdown(report), media_type=rr.MediaType.MARKDOWN),
                     static=True)


def report_markdown(report: Mapping[str, Json], depth: int = 0) -> str:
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
