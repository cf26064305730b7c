"""Synthetic stereo scenes closer to real footage: a hand with its forearm and moving fingers.

Built on :class:`capture.hand_scene.HandScene` (its ray-cast, Lambert-shaded palm ellipsoid, noise,
flicker, motion blur and occluder). Added here:

- a **forearm** (a tapered cylinder, 2.1 cm radius at the wrist, thickening towards the elbow)
  from the wrist down and away until it leaves the image, and four **fingers** (capsules) that
  open and close (changing the blob's shape);
- a **skin-toned** wall and wooden desk (hues and saturations of skin), so colour alone does not
  separate the hand;
- **white-balance and exposure drift** (slow per-channel gains), on top of the flicker;
- **wide-baseline toed-in rigs** (:func:`make_converging_rig`, up to 80 deg between the optical
  axes, both cameras about 1 m from the work point, webcam-like 720x720 at f ~ 650 px);
- the hand **entering one view late**: it starts outside the right camera's field of view and
  moves into it (``late_entry``).

Ground truth is the 3-D palm centre (the ellipsoid's centre); :attr:`ArmScene.visible` says per
frame and view whether the palm is inside the image and not hidden.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from trajsig.calibration.projection import project, to_right
from trajsig.calibration.rig import Camera, StereoRig
from trajsig.capture.hand_scene import HandScene, SceneConfig, _rot
from trajsig.capture.paths import minimum_jerk

_SHIFT = 4                       # sub-pixel bits of cv2 drawing
_SKIN_HSV_DESK = (14, 105, 165)  # OpenCV HSV of the wooden desk (skin-like)
_SKIN_HSV_WALL = (18, 60, 215)   # beige wall


def make_converging_rig(angle_deg: float = 74.0, distance: float = 1.0, f_px: float = 650.0,
                        size: tuple[int, int] = (720, 720), seed: int = 0) -> StereoRig:
    """Two webcams ``distance`` (m) from a work point, their optical axes ``angle_deg`` apart.

    The left camera is the world frame looking along +z at the work point (0, 0, distance); the
    right camera is turned by ``angle_deg`` about y, looking at the same point from the right.
    Small lens distortion and principal-point offsets vary with ``seed``.
    """
    rng = np.random.default_rng(seed)
    w, h = size
    cams = []
    for _ in range(2):
        f = f_px * (1 + rng.uniform(-0.02, 0.02))
        K = np.array([[f, 0, (w - 1) / 2 + rng.uniform(-8, 8)], [0, f, (h - 1) / 2 + rng.uniform(-8, 8)],
                      [0, 0, 1.0]])
        dist = np.array([rng.uniform(-0.06, -0.02), rng.uniform(0.0, 0.03), 0.0, 0.0, 0.0])
        cams.append(Camera(K, dist, size))
    th = np.deg2rad(angle_deg)
    z_r = np.array([-np.sin(th), 0.0, np.cos(th)])          # right optical axis in the world
    centre = np.array([0.0, 0.0, distance]) - distance * z_r
    R_wr = _rot(1, -th)                                      # right camera axes in the world
    R = R_wr.T
    return StereoRig(cams[0], cams[1], R, -R @ centre)


@dataclass(frozen=True)
class ArmConfig:
    """The forearm, fingers, lighting drift and late entry of an :class:`ArmScene`.

    Attributes:
        rig_angle_deg: angle between the optical axes (the hand is turned to face between them).
        arm_radius: forearm radius at the wrist (m); arm_growth: extra radius towards the elbow (m).
        finger_radius: (m); finger_length: (closed, open) length (m); finger_rate: open/close (Hz).
        wb_drift: peak relative per-channel gain drift (white balance); exposure_drift: peak
            relative global gain drift (auto exposure).
        late_entry: seconds during which the hand moves into the right view from outside it
            (0 = in both views from the start).
        entry_offset: distance (m) outside the work point along the right image's x axis where
            the hand starts.
        skin_room: skin-toned wall and desk (else the cluttered backgrounds of HandScene).
    """

    rig_angle_deg: float = 74.0
    arm_radius: float = 0.019
    arm_growth: float = 0.008
    finger_radius: float = 0.0065
    finger_length: tuple[float, float] = (0.03, 0.075)
    finger_rate: float = 0.4
    wb_drift: float = 0.08
    exposure_drift: float = 0.12
    late_entry: float = 0.0
    entry_offset: float = 0.75
    skin_room: bool = True


class ArmScene(HandScene):
    """A :class:`HandScene` whose hand has a forearm and fingers, in a skin-toned room.

    Parameters
    ----------
    rig : StereoRig
        E.g. :func:`make_converging_rig`.
    config : SceneConfig
        Path, frames, palm semi-axes (default here 4.5 x 5 x 1.8 cm), noise, blur, occluder...
    arm : ArmConfig
    """

    def __init__(self, rig: StereoRig, config: SceneConfig | None = None,
                 arm: ArmConfig | None = None) -> None:
        self.arm = arm or ArmConfig()
        self._face = _rot(1, -np.deg2rad(self.arm.rig_angle_deg) / 2)    # palm faces between the cameras
        super().__init__(rig, config or SceneConfig(hand_axes=(0.045, 0.05, 0.018), deform=0.03,
                                                    light_dir=(-0.3, -0.5, -0.8)))
        uv = (self.truth.uv_left, self.truth.uv_right)
        xyz_cam = (self.truth.xyz, to_right(rig, self.truth.xyz))
        vis = np.zeros((self.config.n_frames, 2), bool)
        for v, cam in enumerate(self.cameras):
            w, h = cam.image_size
            m = self.truth.radius_px[:, v]
            vis[:, v] = ((xyz_cam[v][:, 2] > 0.1) & (uv[v][:, 0] > m) & (uv[v][:, 0] < w - 1 - m)
                         & (uv[v][:, 1] > m) & (uv[v][:, 1] < h - 1 - m) & ~self.truth.hidden)
        self.visible = vis
        n = self.config.n_frames
        ph = np.random.default_rng(self.config.seed + 99).uniform(0, 2 * np.pi, 4)
        s = np.arange(n) / max(n - 1, 1)
        self._gains = np.column_stack([1 + self.arm.wb_drift * np.sin(2 * np.pi * s + ph[c])
                                       for c in range(3)])
        self._gains *= (1 + self.arm.exposure_drift * np.sin(np.pi * s + ph[3]))[:, None]

    # --- geometry ---------------------------------------------------------------------------------
    def _centre(self, t: np.ndarray) -> np.ndarray:
        t = np.asarray(t, dtype=np.float64)
        a = getattr(self, "arm", None) or ArmConfig()
        p = self.config.path.positions(t - self.config.lead_in - a.late_entry)
        if a.late_entry <= 0:
            return p
        th = np.deg2rad(a.rig_angle_deg)
        x_r = np.array([np.cos(th), 0.0, np.sin(th)])              # right image x axis in the world
        p0 = self.config.path.positions(np.zeros(1))[0]
        s = minimum_jerk((t - self.config.lead_in) / a.late_entry)[:, None]
        entry = p0 + a.entry_offset * x_r + (p0 - (p0 + a.entry_offset * x_r)) * s
        return np.where((t - self.config.lead_in < a.late_entry)[:, None], entry, p)

    def _hand_rotation(self, t: float) -> np.ndarray:
        ph = 2 * np.pi * t
        return self._face @ _rot(2, 0.2 * np.sin(0.5 * ph)) @ _rot(0, 0.15 * np.sin(0.3 * ph))

    def _limbs(self, t: float) -> tuple[np.ndarray, np.ndarray, list[tuple[np.ndarray, np.ndarray]]]:
        """Forearm axis points (M, 3), their radii (M,), finger (base, tip) pairs; world frame."""
        a, c = self.arm, self._centre(np.array([t]))[0]
        R = self._hand_rotation(t)
        u, v = R @ np.array([0.0, -1.0, 0.0]), R @ np.array([1.0, 0.0, 0.0])     # fingers up, across
        ay = self.config.hand_axes[1]
        wrist = c - u * 0.9 * ay
        d = self._face @ np.array([0.12, 1.0, 0.35])
        d /= np.linalg.norm(d)
        s = np.linspace(0.0, 1.6, 48)
        pts = wrist[None] + s[:, None] * d[None]
        radii = a.arm_radius + a.arm_growth * np.minimum(s / 0.3, 1.0)
        opening = 0.5 + 0.5 * np.sin(2 * np.pi * a.finger_rate * t)
        length = a.finger_length[0] + (a.finger_length[1] - a.finger_length[0]) * opening
        fingers = []
        for off, fan in zip((-0.02, -0.007, 0.007, 0.02), (-0.28, -0.09, 0.09, 0.28), strict=True):
            base = c + u * 0.75 * ay + v * off
            f = np.cos(fan * opening) * u + np.sin(fan * opening) * v
            fingers.append((base, base + f * length))
        return pts, radii, fingers

    # --- rendering ------------------------------------------------------------------------------
    def _limb_alpha(self, view: int, t: float) -> np.ndarray:
        """(H, W) float32 coverage of forearm and fingers in ``view`` (anti-aliased raster)."""
        cam = self.cameras[view]
        w, h = cam.image_size
        canvas = np.zeros((h, w), np.uint8)
        pts, radii, fingers = self._limbs(t)

        def cam_pts(x: np.ndarray) -> np.ndarray:
            return x if view == 0 else to_right(self.rig, x)

        pc = cam_pts(pts)
        ok = pc[:, 2] > 0.08
        if ok.sum() >= 2:
            uv = project(cam, pc[ok])
            rho = cam.fx * radii[ok] / pc[ok, 2]
            tang = np.gradient(uv, axis=0)
            nrm = np.column_stack([-tang[:, 1], tang[:, 0]])
            nrm /= np.linalg.norm(nrm, axis=1, keepdims=True) + 1e-12
            poly = np.concatenate([uv + nrm * rho[:, None], (uv - nrm * rho[:, None])[::-1]])
            poly = np.clip(poly, -4 * w, 5 * w)
            cv2.fillPoly(canvas, [np.round(poly * (1 << _SHIFT)).astype(np.int32)], 255, cv2.LINE_AA, _SHIFT)
        for base, tip in fingers:
            bc, tc = cam_pts(base[None])[0], cam_pts(tip[None])[0]
            if min(bc[2], tc[2]) <= 0.08:
                continue
            p0, p1 = project(cam, bc[None])[0], project(cam, tc[None])[0]
            th = max(round(2 * cam.fx * self.arm.finger_radius / bc[2]), 1)
            cv2.line(canvas, tuple(int(v) for v in np.round(p0 * (1 << _SHIFT))),
                     tuple(int(v) for v in np.round(p1 * (1 << _SHIFT))), 255, th, cv2.LINE_AA, _SHIFT)
        return canvas.astype(np.float32) / 255.0

    def _hand_layer(self, view: int, t: float):
        """Palm (ray-cast) over forearm and fingers (raster), as coverage + premultiplied colour in
        the bounding box of both."""
        A_full = self._limb_alpha(view, t)
        palm = super()._hand_layer(view, t)
        x, y, bw, bh = cv2.boundingRect((A_full > 0).astype(np.uint8))
        boxes = ([(x, y, x + bw, y + bh)] if bw > 0 else []) + ([palm[0]] if palm is not None else [])
        if not boxes:
            return None
        X0, Y0 = min(b[0] for b in boxes), min(b[1] for b in boxes)
        X1, Y1 = max(b[2] for b in boxes), max(b[3] for b in boxes)
        A = A_full[Y0:Y1, X0:X1].copy()
        skin = np.asarray(self.config.skin_rgb, np.float32) * np.float32(0.8)
        C = A[..., None] * skin[None, None, :]
        if palm is not None:
            (x0, y0, x1, y1), ap, cp = palm
            sl = (slice(y0 - Y0, y1 - Y0), slice(x0 - X0, x1 - X0))
            C[sl] = cp + (1 - ap)[..., None] * C[sl]
            A[sl] = ap + (1 - ap) * A[sl]
        return (X0, Y0, X1, Y1), A, C

    def silhouette_centroid(self, view: int, k: int) -> np.ndarray:
        """(2,) area centroid of the palm alone (the forearm and fingers excluded)."""
        lay = HandScene._hand_layer(self, view, float(self._t[k]))
        if lay is None:
            return np.full(2, np.nan)
        (x0, y0, _, _), al, _ = lay
        ys, xs = np.mgrid[0:al.shape[0], 0:al.shape[1]]
        m = float(al.sum())
        return np.array([x0 + (al * xs).sum() / m, y0 + (al * ys).sum() / m])

    def _background(self, view: int, rng: np.random.Generator, uv: np.ndarray) -> np.ndarray:
        """A beige wall above a wooden desk (both skin-like in hue), with a few objects."""
        if not self.arm.skin_room:
            return super()._background(view, rng, uv)
        w, h = self.cameras[view].image_size
        yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)

        def rgb(hsv: tuple[float, float, float]) -> np.ndarray:
            return cv2.cvtColor(np.uint8([[hsv]]), cv2.COLOR_HSV2RGB)[0, 0].astype(np.float32) / 255.0

        horizon = h * rng.uniform(0.35, 0.5)
        wall = rgb(_SKIN_HSV_WALL) * (0.9 + 0.1 * np.cos(xx / w * 2.0 + rng.uniform(0, 6)))[..., None]
        grain = 0.85 + 0.15 * np.sin(xx / rng.uniform(9, 15) + 3 * np.sin(yy / 60.0)) ** 2
        desk = rgb(_SKIN_HSV_DESK) * grain[..., None]
        img = np.where((yy > horizon)[..., None], desk, wall).astype(np.float32)
        for _ in range(max(self.config.n_clutter // 8, 2)):
            col = tuple(float(v) for v in rng.uniform(0.1, 0.9, 3))
            cx, cy = rng.uniform(0, w), rng.uniform(0, h)
            sx, sy = rng.uniform(15, 60), rng.uniform(10, 40)
            if np.all(np.isfinite(uv)) and np.min(np.hypot(uv[:, 0] - cx, uv[:, 1] - cy)) < max(sx, sy) + 50:
                continue
            cv2.rectangle(img, (int(cx - sx), int(cy - sy)), (int(cx + sx), int(cy + sy)), col, -1,
                          cv2.LINE_AA)
        return np.ascontiguousarray(img)

    def render(self, k: int) -> tuple[np.ndarray, np.ndarray]:
        """Frame ``k`` with the white-balance/exposure drift applied (uint8 BGR or grey)."""
        cached = self._cache is not None and self._cache[0] == k
        left, right = super().render(k)
        if cached:
            return left, right
        g = self._gains[k]
        out = []
        for img in (left, right):
            if img.ndim == 2:
                out.append(cv2.convertScaleAbs(img, alpha=float(g.mean())))
            else:
                ramp = np.arange(256, dtype=np.float32)
                luts = [np.clip(ramp * gc + 0.5, 0, 255).astype(np.uint8) for gc in (g[2], g[1], g[0])]
                chans = zip(cv2.split(img), luts, strict=True)
                out.append(cv2.merge([cv2.LUT(ch, lut) for ch, lut in chans]))
        self._cache = (k, (out[0], out[1]))
        return out[0], out[1]
