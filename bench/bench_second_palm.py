"""The second-palm size gate of the foreground tracker (``ForegroundTrackerConfig.second_palm_size``,
review rev13 F4): the true palm's radius / reference ratio on the bench scenes, and the tracking
figures with each factor tried.

For every candidate the tracker ranks (``CandidateChecks._ranked``, before its tests), the one that
is the true palm (within 0.5 of the scene's projected palm radius of the projected palm centre, in
a view where the palm is visible: inside the image, not under the card) gives its ratio: radius /
the running reference, or, with no reference (lost for long),
radius / the median of every paired radius. The gate must hold that ratio's spread either way:
``max(ratio, 1 / ratio)``. Per factor the foreground tracker's figures: tracked of visible, 3-D RMS
of the tracked visible pairs, false points (a 3-D point where the palm is not visible in both
views), frames to come back after the card (arm scenes) or the jump (jump scenes).

Scenes: bench_tracking.py's two 150-pair hand scenes (MJPG), bench_tracking_arm.py's four 60-pair arm
rows, the long arm scene as H.264 (``/work/x264/defaults``, ``/work/x264/crf20``, when present) and
the jump scene of tests/capture/test_fg_light.py-like construction (480x480, 4 and 6 frames of
motion skipped at frame 24, light frames after 3 steady commits).

Usage: ``python bench/bench_second_palm.py OUT.jsonl 1.25 [1.15 1.35 ...]`` (one JSON line per
scene and factor; the ratios for the first factor); ``--table OUT.jsonl`` prints the Markdown tables.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import os
import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import bench_tracking_arm as bta
from bench_tracking import palm_visible, write_videos
from trajsig.calibration.synthetic import make_tm765_rig
from trajsig.capture.arm_scene import ArmConfig, ArmScene, make_converging_rig
from trajsig.capture.candidate_checks import CandidateChecks
from trajsig.capture.fg_light import LightConfig
from trajsig.capture.fg_tracker import ForegroundTrackerConfig, ForegroundViewTracker
from trajsig.capture.hand_scene import HandScene, SceneConfig
from trajsig.capture.paths import HandPath
from trajsig.capture.sources import StereoSource, open_source, scene_stereo_source
from trajsig.capture.stereo_tracking import StereoTrackingConfig, track_stereo

X264 = Path("/work/x264")
JUMP_AT, JUMP_N = 24, 40
#: scenes run: those whose name contains one of these (env. BENCH_SCENES, comma-separated; all)
ONLY = os.environ.get("BENCH_SCENES", "").split(",")

#: the truth of the scene being tracked: (N, 2, 2) palm centre per frame and view (px), (N, 2) radius
_TRUTH: dict[str, np.ndarray] = {}
_RATIOS: list[dict] = []
_orig_ranked = CandidateChecks._ranked
_orig_reversed = ForegroundViewTracker.reversed_in_time


def _ranked(self, cands, pred, ref):  # type: ignore[no-untyped-def]
    """The tracker's ranking, recording each true palm candidate's ratio first."""
    uv, rad = _TRUTH.get("uv"), _TRUTH.get("rad")
    f = self._frame_no
    mirror = getattr(self, "_pg_mirror", None)
    if mirror is not None:
        f = 2 * mirror - 1 - f
    if uv is not None and 0 <= f < len(uv):
        size = ref if np.isfinite(ref) else float(np.median(self._sizes)) if self._sizes else np.nan
        for cd in cands:
            if cd.from_template or not np.isfinite(size):
                continue
            d = np.hypot(*(uv[f] - cd.centre).T)
            v = int(np.argmin(d))
            if d[v] < 0.5 * rad[f, v] and _TRUTH["vis"][f, v]:
                _RATIOS.append({"f": int(f), "ratio": float(cd.radius / size), "second": bool(cd.second),
                                "lost": bool(not np.isfinite(ref)),
                                "truth_ratio": float(cd.radius / rad[f, v])})
    return _orig_ranked(self, cands, pred, ref)


def _reversed(self):  # type: ignore[no-untyped-def]
    twin = _orig_reversed(self)
    twin._pg_mirror = self._frame_no
    return twin


CandidateChecks._ranked = _ranked
ForegroundViewTracker.reversed_in_time = _reversed


def _figures(res, xyz: np.ndarray, vis: np.ndarray, hidden: np.ndarray | None, jump: bool) -> dict:
    ok = np.all(np.isfinite(res.trajectory.xyz), axis=1)
    err = 1000 * np.linalg.norm(res.trajectory.xyz - xyz, axis=1)
    good = ok & vis
    back = np.nan
    if jump:
        after = np.flatnonzero(ok[JUMP_AT:])
        back = float(after[0] + 1) if after.size else np.inf
    elif hidden is not None and hidden.any() and np.flatnonzero(hidden)[-1] + 1 < len(ok):
        after = np.flatnonzero(ok[np.flatnonzero(hidden)[-1] + 1:])
        back = float(after[0] + 1) if after.size else np.inf
    return {"tracked": int(good.sum()), "visible": int(vis.sum()),
            "rms_mm": float(np.sqrt(np.mean(err[good] ** 2))) if good.any() else np.nan,
            "false": int(np.count_nonzero(ok & ~vis)), "back": back,
            "max_mm": float(err[good].max()) if good.any() else np.nan,
            "over10": int(np.count_nonzero(err[good] > 10.0))}


def _run(name: str, source_fn, rig, truth, xyz, vis2, hidden, factors, out, jump=False,
         light_after=3) -> None:
    """Track one scene with each factor (``vis2``: (N, 2) bool, the palm visible per frame and view)."""
    if not any(o in name for o in ONLY):
        return
    vis = vis2.all(axis=1)
    _TRUTH["vis"] = vis2
    _TRUTH["uv"] = np.stack([truth.uv_left, truth.uv_right], axis=1)
    _TRUTH["rad"] = truth.radius_px
    for i, k in enumerate(factors):
        _RATIOS.clear()
        fc = ForegroundTrackerConfig(second_palm_size=k, light=LightConfig(light_after=light_after))
        cfg = StereoTrackingConfig(segmentation="foreground", foreground=fc, parallel_views=not jump)
        res = track_stereo(source_fn(), rig, cfg)
        row = {"scene": name, "factor": k, **_figures(res, xyz, vis, hidden, jump),
               "load": os.getloadavg()[0]}
        if i == 0:
            row["ratios"] = list(_RATIOS)
        out.write(json.dumps(row) + "\n")
        out.flush()
        print(name, k, {a: b for a, b in row.items() if a != "ratios"}, len(_RATIOS), flush=True)


def main(path: str, factors: list[float]) -> None:
    with open(path, "a") as out, tempfile.TemporaryDirectory() as tmp:
        # the jump scene (jump_proto.py / test_fg_light.py)
        rig = make_converging_rig(74.0, f_px=430.0, size=(480, 480), seed=1)
        for skip in (4, 6):
            cfg = SceneConfig(path=HandPath(shape="figure8", center=(0.0, 0.0, 1.0), extent=0.2,
                                            duration=2.0),
                              n_frames=JUMP_N + skip, fps=30, hand_axes=(0.045, 0.05, 0.018), deform=0.03,
                              light_dir=(-0.3, -0.5, -0.8), n_distractors=0, supersample=2, seed=3)
            sc = ArmScene(rig, cfg, ArmConfig(rig_angle_deg=74.0, late_entry=0.0, skin_room=False))
            src = np.array([k if k < JUMP_AT else k + skip for k in range(JUMP_N)])

            class Jumped:
                def __init__(self, sc=sc, skip=skip) -> None:
                    self.config = dataclasses.replace(sc.config, n_frames=JUMP_N)
                    self.cameras = sc.cameras
                    self._sc, self._skip = sc, skip

                @functools.cache  # noqa: B019
                def render(self, k):
                    return self._sc.render(k if k < JUMP_AT else k + self._skip)

            jumped = Jumped()
            t = sc.truth
            tr = dataclasses.replace(t, uv_left=t.uv_left[src], uv_right=t.uv_right[src],
                                     radius_px=t.radius_px[src])
            _run(f"jump {skip}", lambda j=jumped: scene_stereo_source(j), rig, tr, t.xyz[src],
                 sc.visible[src], None, factors, out, jump=True)
        # the long arm scene as H.264
        name, angle, mono, room, late, codec, n = bta.LONG_SCENE
        sc = bta._scene(angle, mono, room, late, n)
        for enc in ("defaults", "crf20"):
            d = X264 / enc
            if (d / "left.mp4").exists():
                _run(f"long x264 {enc}", lambda d=d: StereoSource(open_source(d / "left.mp4"),
                                                                  open_source(d / "right.mp4")),
                     sc.rig, sc.truth, sc.truth.xyz, sc.visible, sc.truth.hidden, factors, out)
        # the arm rows (60 pairs)
        cache: dict[tuple, tuple] = {}
        for name, angle, mono, room, late, codec in bta.SCENES:
            key = (angle, mono, room, late)
            if key not in cache:
                s = bta._scene(angle, mono, room, late, 60)
                cache[key] = (s, [s.render(k) for k in range(60)])
            s, frames = cache[key]
            sub = Path(tmp) / f"arm{len(os.listdir(tmp))}"
            sub.mkdir()
            left, right = bta._write(frames, s.rig.left.image_size, sub, codec, mono)
            _run(f"arm {name} {codec}", lambda a=left, b=right: StereoSource(open_source(a), open_source(b)),
                 s.rig, s.truth, s.truth.xyz, s.visible, s.truth.hidden, factors, out)
        # bench_tracking.py's hand scenes
        for hname, mono in (("colour", False), ("monochrome", True)):
            hrig = make_tm765_rig(seed=0)
            hs = HandScene(hrig, SceneConfig(path=HandPath(shape="figure8", duration=150 / 25.0),
                                             n_frames=150, monochrome=mono, seed=7))
            sub = Path(tmp) / f"hand{hname}"
            sub.mkdir()
            left, right = write_videos(hs, sub)
            _run(f"hand {hname} 150", lambda a=left, b=right: StereoSource(open_source(a), open_source(b)),
                 hrig, hs.truth, hs.truth.xyz, palm_visible(hs), hs.truth.hidden, factors, out)


def table(path: str) -> None:
    """Print the Markdown tables of a JSON-lines file written by :func:`main`."""
    with open(path) as fh:
        rows = [json.loads(line) for line in fh]
    print("| scene | true-palm candidates (tracking / lost) | of them second palms | "
          "max(r, 1/r): median | 95th pct | 99th pct | max | r range |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- |")
    every = []
    for row in rows:
        if "ratios" not in row:
            continue
        rs = row["ratios"]
        r = np.array([x["ratio"] for x in rs])
        every += rs
        if not r.size:
            print(f"| {row['scene']} | 0 | | | | | | |")
            continue
        m = np.maximum(r, 1 / r)
        n_lost = sum(x["lost"] for x in rs)
        n_sec = sum(x["second"] for x in rs)
        print(f"| {row['scene']} | {len(rs) - n_lost} / {n_lost} | {n_sec} | {np.median(m):.3f} | "
              f"{np.percentile(m, 95):.3f} | {np.percentile(m, 99):.3f} | {m.max():.3f} | "
              f"{r.min():.3f}-{r.max():.3f} |")
    for label, sel in (("all", lambda x: True), ("all, second palms", lambda x: x["second"]),
                       ("all, tracking", lambda x: not x["lost"]), ("all, lost", lambda x: x["lost"])):
        r = np.array([x["ratio"] for x in every if sel(x)])
        if r.size:
            m = np.maximum(r, 1 / r)
            print(f"| {label} | {r.size} | | {np.median(m):.3f} | {np.percentile(m, 95):.3f} | "
                  f"{np.percentile(m, 99):.3f} | {m.max():.3f} | {r.min():.3f}-{r.max():.3f} |")
    print()
    print("| scene | factor | tracked of visible | 3-D RMS (mm) | pairs > 10 mm | largest (mm) | "
          "false points | back after the card / jump | load |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for row in sorted(rows, key=lambda x: (x["scene"], x["factor"])):
        print(f"| {row['scene']} | {row['factor']:.2f} | {row['tracked']}/{row['visible']} "
              f"({100 * row['tracked'] / max(row['visible'], 1):.1f} %) | {row['rms_mm']:.2f} | "
              f"{row['over10']} | "
              f"{row['max_mm']:.1f} | {row['false']} | {row['back']:.0f} | {row['load']:.1f} |")


if __name__ == "__main__":
    if sys.argv[1] == "--table":
        table(sys.argv[2])
    else:
        main(sys.argv[1], [float(a) for a in sys.argv[2:]])
