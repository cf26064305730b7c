"""Synthetic stereo hand-motion scenes with exact ground truth.

A skin-coloured ellipsoid ("hand"), Lambert-shaded under a directional light and slowly
deforming, moves along a :class:`capture.paths.HandPath` about 1 m in front of a
:class:`calibration.StereoRig`. Each view is ray-cast through the rig's real camera model
(distortion included): every pixel's ray is the undistorted direction of that (distorted) pixel,
so the image is exactly what the calibrated camera would see. Pixels are anti-aliased by
``supersample``² rays per pixel. Backgrounds are cluttered (rectangles, ellipses, gradients) with
static skin-coloured distractors; lighting flickers, sensor noise is added, motion blur and an
occluding card are optional, and the output can be monochrome.

Ground truth ("centre"): the 3-D centre of the ellipsoid (world = left camera frame, metres) and
its projection through each camera (distorted pixels). The silhouette centroid of an ellipsoid is
not exactly the projection of its centre under perspective; the offset grows as (r / Z)² times the
image distance from the principal point (about 0.05 px for a 2 cm hand at 1 m and 200 px from the
centre; :func:`silhouette_bias_px` measures it on the render).
"""

from __future__ import annotations

import csv
import io
from collections.abc import Iterator
from dataclasses import dataclass, field

import cv2
import numpy as np
from trajsig.calibration.projection import project, to_right, undistort_normalized
from trajsig.calibration.rig import Camera, StereoRig
from trajsig.capture.errors import CaptureError
from trajsig.capture.paths import HandPath

#: Mean skin albedo (linear RGB in [0, 1]) of the synthetic hand.
SKIN_RGB = (0.86, 0.62, 0.50)


@dataclass(frozen=True)
class SceneConfig:
    """Parameters of a synthetic hand scene.

    Attributes:
        path: the 3-D hand path (metres, world = left camera frame).
        n_frames: number of frames; fps: frame rate (Hz).
        lead_in: seconds of rest before the stroke starts.
        hand_axes: ellipsoid semi-axes (m); about 30 px across at 1 m with f = 1000 px.
        deform: relative amplitude of the slow semi-axis oscillation (0 = rigid).
        skin_rgb: hand albedo (RGB, 0..1).
        light_dir: direction *towards* the light in the world frame (normalised internally).
        ambient: ambient light fraction (the unlit side has this brightness).
        flicker: peak relative global brightness change per frame (mains flicker + AGC).
        noise_sigma: sensor noise standard deviation in grey levels (0..255).
        motion_blur: number of sub-exposures averaged per frame (1 = no blur).
        exposure: exposure time as a fraction of the frame interval (for motion blur).
        occlusion: (first frame, count) in which a card hides the hand in both views, or None.
        monochrome: render single-channel grey frames.
        n_clutter: background clutter shapes per view; n_distractors: skin-coloured blobs per view.
        supersample: rays per pixel along each axis inside the hand's bounding box.
        seed: random seed (backgrounds, noise, flicker): the scene is deterministic.
    """

    path: HandPath = field(default_factory=HandPath)
    n_frames: int = 125
    fps: float = 25.0
    lead_in: float = 0.0
    hand_axes: tuple[float, float, float] = (0.016, 0.019, 0.012)
    deform: float = 0.05
    skin_rgb: tuple[float, float, float] = SKIN_RGB
    light_dir: tuple[float, float, float] = (-0.6, -0.5, -0.6)
    ambient: float = 0.45
    flicker: float = 0.04
    noise_sigma: float = 2.0
    motion_blur: int = 1
    exposure: float = 0.5
    occlusion: tuple[int, int] | None = None
    monochrome: bool = False
    n_clutter: int = 40
    n_distractors: int = 2
    supersample: int = 3
    seed: int = 0

    def __post_init__(self) -> None:
        if self.n_frames < 1 or self.fps <= 0:
            raise CaptureError("scene needs n_frames >= 1 and fps > 0")
        if min(self.hand_axes) <= 0:
            raise CaptureError("hand semi-axes must be positive")
        if self.motion_blur < 1 or self.supersample < 1:
            raise CaptureError("motion_blur and supersample must be >= 1")


@dataclass(frozen=True, eq=False)
class SceneTruth:
    """Ground truth of a rendered scene.

    Attributes:
        t: (N,) frame times (s); frame: (N,) frame indices.
        xyz: (N, 3) 3-D hand centre (world = left camera frame, m).
        uv_left, uv_right: (N, 2) projected hand centre in each view (distorted pixels).
        hidden: (N,) True where the occluder hides the hand in both views.
        radius_px: (N, 2) approximate hand radius in pixels in (left, right).
    """

    t: np.ndarray
    frame: np.ndarray
    xyz: np.ndarray
    uv_left: np.ndarray
    uv_right: np.ndarray
    hidden: np.ndarray
    radius_px: np.ndarray

    def csv_text(self) -> str:
        """``frame,t,x,y,z,u_left,v_left,u_right,v_right,hidden`` CSV text."""
        out = io.StringIO()
        w = csv.writer(out, lineterminator="\n")
        w.writerow(["frame", "t", "x", "y", "z", "u_left", "v_left", "u_right", "v_right", "hidden"])
        for i in range(self.t.size):
            w.writerow([int(self.frame[i]), repr(float(self.t[i])), *(repr(float(v)) for v in self.xyz[i]),
                        *(repr(float(v)) for v in self.uv_left[i]),
                        *(repr(float(v)) for v in self.uv_right[i]), int(self.hidden[i])])
        return out.getvalue()


def _rot(axis: int, angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    m = np.eye(3)
    m[i, i], m[i, j], m[j, i], m[j, j] = c, -s, s, c
    return m


def _ray_map(camera: Camera) -> np.ndarray:
    """(H+2, W+2, 2) float64 ideal normalised coordinates of pixel centres (-1..W, -1..H)."""
    w, h = camera.image_size
    xs, ys = np.meshgrid(np.arange(-1, w + 1, dtype=np.float64), np.arange(-1, h + 1, dtype=np.float64))
    pts = np.column_stack([xs.ravel(), ys.ravel()])
    return undistort_normalized(camera, pts).reshape(h + 2, w + 2, 2)


def _hsv_colour(rng: np.random.Generator, skin_like: bool) -> np.ndarray:
    """A random RGB colour (0..1); non-skin hues unless ``skin_like``."""
    if skin_like:
        h = rng.uniform(8, 22)
        s = rng.uniform(90, 130)
        v = rng.uniform(170, 230)
    else:
        h = rng.uniform(35, 150) if rng.random() < 0.7 else rng.uniform(0, 180)
        s = rng.uniform(0, 60) if not 35 <= h <= 150 else rng.uniform(20, 255)
        v = rng.uniform(40, 250)
    hsv = np.uint8([[[h, s, v]]])
    return cv2.cvtColor(hsv, cv2.COLOR_HSV2RGB)[0, 0].astype(np.float64) / 255.0


class HandScene:
    """A deterministic synthetic stereo hand scene; frames are rendered on demand.

    Frames are (H, W, 3) uint8 BGR (OpenCV order) or (H, W) uint8 when monochrome.
    """

    def __init__(self, rig: StereoRig, config: SceneConfig | None = None) -> None:
        self.rig = rig
        self.config = cfg = config or SceneConfig()
        self.cameras = (rig.left, rig.right)
        t = np.arange(cfg.n_frames) / cfg.fps
        self._t = t
        self._maps = [_ray_map(c) for c in self.cameras]
        rng = np.random.default_rng(cfg.seed)
        self._flicker = 1.0 + cfg.flicker * np.clip(
            np.sin(2 * np.pi * 0.37 * np.arange(cfg.n_frames) + rng.uniform(0, 6.3)) * 0.6
            + rng.normal(0, 0.5, cfg.n_frames), -1.0, 1.0)
        xyz = self._centre(t)
        uv_l = project(rig.left, xyz)
        uv_r = project(rig.right, to_right(rig, xyz))
        hidden = np.zeros(cfg.n_frames, dtype=bool)
        if cfg.occlusion is not None:
            a, n = cfg.occlusion
            hidden[max(a, 0):max(a + n, 0)] = True
        r_m = float(np.mean(cfg.hand_axes))
        rad = np.column_stack([rig.left.fx * r_m / xyz[:, 2], rig.right.fx * r_m / to_right(rig, xyz)[:, 2]])
        self.truth = SceneTruth(t=t, frame=np.arange(cfg.n_frames), xyz=xyz, uv_left=uv_l,
                                uv_right=uv_r, hidden=hidden, radius_px=rad)
        w, h = rig.left.image_size
        if rig.right.image_size != (w, h):
            raise CaptureError("the synthetic scene needs two cameras of the same image size")
        self._backgrounds = [self._background(v, rng, uv) for v, uv in enumerate((uv_l, uv_r))]
        self._noise_seed = int(rng.integers(0, 2**31 - 1))
        # Backgrounds in output units (BGR or grey, 0..255) and a bank of sensor noise from which
        # each frame takes a randomly offset window (independent noise per frame, cheaply).
        self._bg_out = []
        for bgi in self._backgrounds:
            bgr = np.ascontiguousarray(bgi[..., ::-1] * 255.0, dtype=np.float32)
            self._bg_out.append(cv2.cvtColor(bgr, cv2.COLOR_BGR2GRAY) if cfg.monochrome else bgr)
        self._noise_margin = 64
        self._noise = []
        for v in (0, 1):
            shp = (h + self._noise_margin, w + self._noise_margin) + (() if cfg.monochrome else (3,))
            bank = np.empty(shp, np.float32)
            cv2.setRNGSeed(self._noise_seed + v)
            cv2.randn(bank, 0.0, float(cfg.noise_sigma))
            bank += 0.5                                   # rounding offset for the uint8 cast
            self._noise.append(bank)
        self._cache: tuple[int, tuple[np.ndarray, np.ndarray]] | None = None

    # --- geometry -----------------------------------------------------------------------
    def _centre(self, t: np.ndarray) -> np.ndarray:
        return self.config.path.positions(np.asarray(t, dtype=np.float64) - self.config.lead_in)

    def _ellipsoid(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Centre (3,) and quadric matrix M (3, 3) of the hand at time t (world frame)."""
        cfg = self.config
        c = self._centre(np.array([t]))[0]
        ax = np.asarray(cfg.hand_axes, dtype=np.float64)
        ph = 2 * np.pi * t
        ax = ax * (1.0 + cfg.deform * np.sin([0.7 * ph, 0.9 * ph + 1.0, 1.1 * ph + 2.0]))
        R = self._hand_rotation(t)
        return c, R @ np.diag(1.0 / ax ** 2) @ R.T

    def _hand_rotation(self, t: float) -> np.ndarray:
        """(3, 3) orientation of the hand ellipsoid at time t (world frame; a slow wobble)."""
        ph = 2 * np.pi * t
        return _rot(2, 0.35 * np.sin(0.5 * ph)) @ _rot(0, 0.25 + 0.2 * np.sin(0.3 * ph)) @ _rot(1, 0.3)

    # --- backgrounds ----------------------------------------------------------------------
    def _background(self, view: int, rng: np.random.Generator, uv: np.ndarray) -> np.ndarray:
        cfg = self.config
        w, h = self.cameras[view].image_size
        yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
        base = _hsv_colour(rng, False)
        g = 0.75 + 0.25 * (np.cos(xx / w * rng.uniform(1, 4) + rng.uniform(0, 6))
                           * np.sin(yy / h * rng.uniform(1, 3) + rng.uniform(0, 6)))
        img = (g[..., None] * base[None, None, :].astype(np.float32)).astype(np.float32)
        for _ in range(cfg.n_clutter):
            col = tuple(float(v) for v in _hsv_colour(rng, False))
            cx, cy = rng.uniform(0, w), rng.uniform(0, h)
            sx, sy = rng.uniform(10, 120), rng.uniform(10, 120)
            if rng.random() < 0.5:
                cv2.rectangle(img, (int(cx - sx), int(cy - sy)), (int(cx + sx), int(cy + sy)), col, -1,
                              cv2.LINE_AA)
            else:
                cv2.ellipse(img, (int(cx), int(cy)), (int(sx), int(sy)), rng.uniform(0, 180), 0, 360, col, -1,
                            cv2.LINE_AA)
        # Skin-coloured static distractors (a face, an arm, a wooden object...), kept clear of
        # the hand's own path so that the truth is unambiguous.
        ok = np.all(np.isfinite(uv), axis=1)
        placed = 0
        for _ in range(200):
            if placed >= cfg.n_distractors:
                break
            cx, cy = rng.uniform(40, w - 40), rng.uniform(40, h - 40)
            sx, sy = rng.uniform(15, 45), rng.uniform(15, 45)
            if ok.any() and np.min(np.hypot(uv[ok, 0] - cx, uv[ok, 1] - cy)) < max(sx, sy) + 60:
                continue
            col = _hsv_colour(rng, True)
            blob = np.zeros((h, w), np.float32)
            cv2.ellipse(blob, (int(cx), int(cy)), (int(sx), int(sy)), rng.uniform(0, 180), 0, 360, 1.0, -1,
                        cv2.LINE_AA)
            shade = (0.7 + 0.3 * np.clip(1 - ((xx - cx + sx / 2) ** 2 + (yy - cy + sy / 2) ** 2)
                                         / (2 * max(sx, sy)) ** 2, 0, 1)).astype(np.float32)
            img = (img * (1 - blob[..., None])
                   + (blob * shade)[..., None] * col[None, None, :].astype(np.float32))
            placed += 1
        return np.ascontiguousarray(img, dtype=np.float32)

    # --- rendering ------------------------------------------------------------------------
    def _hand_layer(self, view: int, t: float
                    ) -> tuple[tuple[int, int, int, int], np.ndarray, np.ndarray] | None:
        """Coverage alpha (h, w) and premultiplied colour (h, w, 3) in a bounding box at time t."""
        cfg = self.config
        cam = self.cameras[view]
        c_w, M_w = self._ellipsoid(t)
        if view == 0:
            c, M = c_w, M_w
            light = np.asarray(cfg.light_dir, dtype=np.float64)
        else:
            c = to_right(self.rig, c_w[None])[0]
            M = self.rig.R @ M_w @ self.rig.R.T
            light = self.rig.R @ np.asarray(cfg.light_dir, dtype=np.float64)
        light = light / np.linalg.norm(light)
        if c[2] <= 0.05:
            return None
        rmax = 1.15 * max(cfg.hand_axes) * (1 + cfg.deform)
        uv = project(cam, c[None])[0]
        w, h = cam.image_size
        rad_px = 1.05 * max(cam.fx, cam.fy) * rmax / (c[2] - rmax) + 3
        x0, x1 = int(np.floor(uv[0] - rad_px)), int(np.ceil(uv[0] + rad_px)) + 1
        y0, y1 = int(np.floor(uv[1] - rad_px)), int(np.ceil(uv[1] + rad_px)) + 1
        x0, y0, x1, y1 = max(x0, 0), max(y0, 0), min(x1, w), min(y1, h)
        if x1 <= x0 or y1 <= y0:
            return None
        S = cfg.supersample
        off = (np.arange(S) + 0.5) / S - 0.5
        px = (np.arange(x0, x1)[:, None] + off[None, :]).ravel()
        py = (np.arange(y0, y1)[:, None] + off[None, :]).ravel()
        # Bilinear interpolation of the per-pixel ray map (the undistortion is smooth).
        m = self._maps[view]
        fx_, fy_ = px + 1.0, py + 1.0
        ix, iy = np.floor(fx_).astype(int), np.floor(fy_).astype(int)
        ax, ay = (fx_ - ix)[None, :, None], (fy_ - iy)[:, None, None]
        sub = m[iy[0]:iy[-1] + 2, ix[0]:ix[-1] + 2]
        ix, iy = ix - ix[0], iy - iy[0]
        m00 = sub[iy][:, ix]
        m01 = sub[iy][:, ix + 1]
        m10 = sub[iy + 1][:, ix]
        m11 = sub[iy + 1][:, ix + 1]
        xy = (m00 * (1 - ax) + m01 * ax) * (1 - ay) + (m10 * (1 - ax) + m11 * ax) * ay
        d = np.concatenate([xy, np.ones((*xy.shape[:2], 1))], axis=2)        # rays (ny, nx, 3)
        Md = d @ M.T
        a = np.einsum("ijk,ijk->ij", d, Md)
        b = Md @ c
        cc = float(c @ M @ c) - 1.0
        disc = b * b - a * cc
        hit = disc > 0
        s = (b - np.sqrt(np.where(hit, disc, 0.0))) / a
        p = d * s[..., None]
        n = (p - c) @ M.T
        n /= np.linalg.norm(n, axis=2, keepdims=True) + 1e-300
        shade = cfg.ambient + (1 - cfg.ambient) * np.clip(n @ light, 0.0, None)
        shade = np.where(hit, shade, 0.0)
        ny, nx = y1 - y0, x1 - x0
        alpha = hit.reshape(ny, S, nx, S).mean(axis=(1, 3))
        sh = shade.reshape(ny, S, nx, S).mean(axis=(1, 3))
        col = sh[..., None] * np.asarray(cfg.skin_rgb)[None, None, :]
        return (x0, y0, x1, y1), alpha.astype(np.float32), col.astype(np.float32)

    def render(self, k: int) -> tuple[np.ndarray, np.ndarray]:
        """The stereo pair of frame ``k``: (left, right) uint8 BGR or grey images."""
        cfg = self.config
        if not 0 <= k < cfg.n_frames:
            raise CaptureError(f"frame {k} outside the scene's 0..{cfg.n_frames - 1}")
        if self._cache is not None and self._cache[0] == k:
            return self._cache[1]
        out = []
        rng = np.random.default_rng(self._noise_seed + k)
        for view in (0, 1):
            img = self._bg_out[view].copy()
            nb = cfg.motion_blur
            times = self._t[k] + (np.arange(nb) + 0.5 - nb / 2) / nb * cfg.exposure / cfg.fps if nb > 1 \
                else np.array([self._t[k]])
            layers = [lay for lay in (self._hand_layer(view, float(tt)) for tt in times) if lay is not None]
            if layers:
                bx0 = min(lay[0][0] for lay in layers)
                by0 = min(lay[0][1] for lay in layers)
                bx1 = max(lay[0][2] for lay in layers)
                by1 = max(lay[0][3] for lay in layers)
                A = np.zeros((by1 - by0, bx1 - bx0), np.float32)
                C = np.zeros((by1 - by0, bx1 - bx0, 3), np.float32)
                for (x0, y0, x1, y1), al, co in layers:
                    A[y0 - by0:y1 - by0, x0 - bx0:x1 - bx0] += al / len(layers)
                    C[y0 - by0:y1 - by0, x0 - bx0:x1 - bx0] += co / len(layers)
                C = C[..., ::-1] * 255.0                      # RGB -> BGR, 0..255
                if cfg.monochrome:
                    C = C @ np.array([0.114, 0.587, 0.299], np.float32)
                    img[by0:by1, bx0:bx1] = img[by0:by1, bx0:bx1] * (1 - A) + C
                else:
                    img[by0:by1, bx0:bx1] = img[by0:by1, bx0:bx1] * (1 - A[..., None]) + C
            if self.truth.hidden[k]:
                self._draw_occluder(img, view, k)
            if cfg.noise_sigma > 0:
                H, W = img.shape[:2]
                m = self._noise_margin
                dx, dy = (int(v) for v in rng.integers(0, m, 2))
                noise = self._noise[view][dy:dy + H, dx:dx + W]
                img = cv2.scaleAdd(img, float(self._flicker[k]), noise)
            else:
                img = img * np.float32(self._flicker[k]) + np.float32(0.5)
            out.append(np.clip(img, 0, 255).astype(np.uint8))
        self._cache = (k, (out[0], out[1]))
        return out[0], out[1]

    def _draw_occluder(self, img: np.ndarray, view: int, k: int) -> None:
        """A matte card (non-skin colour) held in front of the hand, covering it with a margin."""
        uv = (self.truth.uv_left, self.truth.uv_right)[view][k]
        r = self.truth.radius_px[k, view] * 2.2 + 25
        rng = np.random.default_rng(self.config.seed * 7919 + k)
        jx, jy = rng.uniform(-10, 10, 2)
        x0, y0 = int(uv[0] - r + jx), int(uv[1] - 1.3 * r + jy)
        x1, y1 = int(uv[0] + r + jx), int(uv[1] + 1.3 * r + jy)
        c1, c2 = np.array([0.25, 0.35, 0.55]), np.array([0.30, 0.42, 0.62])     # RGB
        if self.config.monochrome:
            w = np.array([0.299, 0.587, 0.114])
            c1, c2 = np.array([c1 @ w]), np.array([c2 @ w])
        else:
            c1, c2 = c1[::-1], c2[::-1]
        cv2.rectangle(img, (x0, y0), (x1, y1), tuple(255.0 * c1), -1, cv2.LINE_AA)
        cv2.rectangle(img, (x0 + 6, y0 + 6), (x1 - 6, y1 - 6), tuple(255.0 * c2), 2, cv2.LINE_AA)

    def frames(self) -> Iterator[tuple[int, float, np.ndarray, np.ndarray]]:
        """Yield ``(index, t, left, right)`` for every frame, rendered one at a time."""
        for k in range(self.config.n_frames):
            left, right = self.render(k)
            yield k, float(self._t[k]), left, right

    def silhouette_centroid(self, view: int, k: int) -> np.ndarray:
        """(2,) area centroid (px) of the noise-free, unblurred hand coverage at frame ``k``."""
        lay = self._hand_layer(view, float(self._t[k]))
        if lay is None:
            return np.full(2, np.nan)
        (x0, y0, _, _), al, _ = lay
        ys, xs = np.mgrid[0:al.shape[0], 0:al.shape[1]]
        m = float(al.sum())
        return np.array([x0 + (al * xs).sum() / m, y0 + (al * ys).sum() / m])


def silhouette_bias_px(scene: HandScene, frames: np.ndarray | None = None) -> np.ndarray:
    """(n, 2) distance (px) between silhouette centroid and projected centre, per frame and view."""
    ks = np.arange(scene.config.n_frames) if frames is None else np.asarray(frames)
    uv = (scene.truth.uv_left, scene.truth.uv_right)
    return np.array([[np.hypot(*(scene.silhouette_centroid(v, int(k)) - uv[v][k])) for v in (0, 1)]
                     for k in ks])
