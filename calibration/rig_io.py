"""Rig files: OpenCV FileStorage YAML with the key names of OpenCV's ``stereo_calib`` sample, the
same keys as JSON, and ROS ``camera_info`` YAML export.

Keys (CONTRACTS.md): ``M1, D1, M2, D2`` (intrinsics, distortion), ``R, T`` (x_right = R x_left + T),
``E, F, R1, R2, P1, P2, Q``, ``image_width, image_height, square_size, rms``. Optional extension
keys: ``image_width2, image_height2`` (only when the right image size differs from the left).
Writes go through the project's one atomic writer, :mod:`trajsig._fileio`.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

import cv2
import numpy as np
from trajsig.calibration.rectify import rectification_products
from trajsig.calibration.rig import Camera, RigError, StereoRig

from trajsig._fileio import atomic_write_many, atomic_write_text

MATRIX_KEYS = ("M1", "D1", "M2", "D2", "R", "T", "E", "F", "R1", "R2", "P1", "P2", "Q")
RECT_KEYS = ("R1", "R2", "P1", "P2", "Q")
REQUIRED = ("M1", "D1", "M2", "D2", "R", "T", "image_width", "image_height")


write_atomic = atomic_write_text
"""The project's one atomic writer (:mod:`trajsig._fileio`; mode 0644 under the usual umask)."""


def rig_to_dict(rig: StereoRig) -> dict[str, np.ndarray | float | int]:
    """All rig-file keys; rectification products computed when the rig has none."""
    rect = dict(rig.rectification) if all(k in rig.rectification for k in RECT_KEYS) \
        else rectification_products(rig)
    w, h = rig.left.image_size
    d: dict[str, np.ndarray | float | int] = {
        "M1": rig.left.K, "D1": rig.left.dist.reshape(1, -1), "M2": rig.right.K,
        "D2": rig.right.dist.reshape(1, -1), "R": rig.R, "T": rig.T.reshape(3, 1),
        "E": rig.E, "F": rig.F,
        **{k: np.asarray(rect[k], dtype=np.float64) for k in RECT_KEYS},
        "image_width": int(w), "image_height": int(h),
        "square_size": float(rig.square_size), "rms": float(rig.rms),
    }
    if rig.right.image_size != rig.left.image_size:
        d["image_width2"], d["image_height2"] = (int(v) for v in rig.right.image_size)
    return d


def rig_from_dict(d: dict, source: str) -> StereoRig:
    """Build a rig from rig-file keys; raises :class:`RigError` naming ``source``."""
    missing = [k for k in REQUIRED if k not in d or d[k] is None]
    if missing:
        raise RigError(f"{source}: rig file lacks key(s) {', '.join(missing)}")
    try:
        arr = {k: np.asarray(d[k], dtype=np.float64) for k in MATRIX_KEYS if d.get(k) is not None}
        w, h = int(d["image_width"]), int(d["image_height"])
        w2 = int(d.get("image_width2", w) or w)
        h2 = int(d.get("image_height2", h) or h)
        sq = d.get("square_size")
        rms = d.get("rms")
        sq = 1.0 if sq is None else float(sq)
        rms = math.nan if rms is None else float(rms)
    except (TypeError, ValueError) as e:
        raise RigError(f"{source}: malformed rig value ({e})") from None
    for k, shape in (("M1", (3, 3)), ("M2", (3, 3)), ("R", (3, 3))):
        if arr[k].size != 9:
            raise RigError(f"{source}: {k} must be 3x3, got {arr[k].shape}")
        arr[k] = arr[k].reshape(shape)
    if arr["T"].size != 3:
        raise RigError(f"{source}: T must have 3 elements, got {arr['T'].size}")
    rect = {}
    for k in RECT_KEYS:
        if k in arr:
            want = {"R1": 9, "R2": 9, "P1": 12, "P2": 12, "Q": 16}[k]
            if arr[k].size != want:
                raise RigError(f"{source}: {k} has {arr[k].size} elements, expected {want}")
            rect[k] = arr[k].reshape({9: (3, 3), 12: (3, 4), 16: (4, 4)}[want])
    try:
        left = Camera(arr["M1"], arr["D1"].reshape(-1), (w, h))
        right = Camera(arr["M2"], arr["D2"].reshape(-1), (w2, h2))
        return StereoRig(left, right, arr["R"], arr["T"].reshape(3), square_size=sq, rms=rms,
                         rectification=rect if len(rect) == len(RECT_KEYS) else {})
    except RigError as e:
        raise RigError(f"{source}: {e}") from None


def rig_to_yaml_text(rig: StereoRig) -> str:
    """The rig as OpenCV FileStorage YAML text."""
    # The classic "%YAML:1.0" header of stereo_calib's files (OpenCV >= 5 writes "%YAML 1.2" by
    # default, which older OpenCV versions may not read).
    fmt = getattr(cv2, "FILE_STORAGE_FORMAT_YAML_1_0", cv2.FILE_STORAGE_FORMAT_YAML)
    fs = cv2.FileStorage("rig.yaml", cv2.FILE_STORAGE_WRITE | cv2.FILE_STORAGE_MEMORY | fmt)
    for k, v in rig_to_dict(rig).items():
        if isinstance(v, np.ndarray):
            fs.write(k, np.ascontiguousarray(v, dtype=np.float64))
        elif isinstance(v, int):
            fs.write(k, int(v))
        else:
            fs.write(k, float(v))
    return fs.releaseAndGetString()


def rig_to_json_text(rig: StereoRig) -> str:
    """The rig as JSON (same keys; matrices as nested lists; NaN rms as null)."""
    out = {}
    for k, v in rig_to_dict(rig).items():
        if isinstance(v, np.ndarray):
            out[k] = v.tolist()
        elif isinstance(v, float) and not math.isfinite(v):
            out[k] = None
        else:
            out[k] = v
    return json.dumps(out, indent=2) + "\n"


def _kind(path: Path) -> str:
    suf = path.suffix.lower()
    if suf in (".yaml", ".yml"):
        return "yaml"
    if suf == ".json":
        return "json"
    raise RigError(f"{path}: rig file must end in .yaml, .yml or .json")


def rig_file_text(rig: StereoRig, path: str | os.PathLike[str]) -> str:
    """The text :func:`save_rig` writes to ``path`` (format chosen by its extension)."""
    p = Path(path)
    return rig_to_yaml_text(rig) if _kind(p) == "yaml" else rig_to_json_text(rig)


def save_rig(rig: StereoRig, path: str | os.PathLike[str]) -> None:
    """Write ``rig`` to ``path`` (.yaml/.yml: OpenCV FileStorage; .json), atomically."""
    write_atomic(path, rig_file_text(rig, path))


def _read_yaml(p: Path) -> dict:
    try:
        text = p.read_text(encoding="utf-8")
    except UnicodeDecodeError:
        raise RigError(f"{p}: not a text rig file") from None
    if not text.lstrip().startswith("%YAML"):
        # OpenCV needs its header; accept plain YAML that otherwise follows its syntax.
        text = "%YAML:1.0\n---\n" + text
    try:
        fs = cv2.FileStorage(text, cv2.FILE_STORAGE_READ | cv2.FILE_STORAGE_MEMORY)
    except (cv2.error, SystemError):
        raise RigError(f"{p}: not a readable OpenCV FileStorage YAML file") from None
    try:
        if not fs.isOpened():
            raise RigError(f"{p}: not a readable OpenCV FileStorage YAML file")
        d: dict = {}
        root = fs.root()
        for k in root.keys():  # noqa: SIM118 (cv2.FileNode is not iterable)
            node = fs.getNode(k)
            if node.isMap() and k in MATRIX_KEYS:
                d[k] = node.mat()
            elif node.isSeq():
                d[k] = [node.at(i).real() for i in range(node.size())]
            elif node.isReal() or node.isInt():
                d[k] = node.real()
            elif node.isString():
                d[k] = node.string()
        return d
    except (cv2.error, SystemError):
        raise RigError(f"{p}: malformed OpenCV FileStorage YAML") from None
    finally:
        fs.release()


def load_rig(path: str | os.PathLike[str]) -> StereoRig:
    """Read a rig file written by :func:`save_rig` (or by OpenCV's ``stereo_calib`` with both
    intrinsics and extrinsics keys in one file). Raises :class:`RigError` with a one-line message."""
    p = Path(path)
    kind = _kind(p)
    if not p.is_file():
        raise RigError(f"{p}: rig file not found")
    if kind == "json":
        try:
            d = json.loads(p.read_text(encoding="utf-8"))
        except (UnicodeDecodeError, json.JSONDecodeError) as e:
            raise RigError(f"{p}: not valid JSON ({e.__class__.__name__})") from None
        if not isinstance(d, dict):
            raise RigError(f"{p}: rig JSON must be an object")
    else:
        d = _read_yaml(p)
    return rig_from_dict(d, str(p))


def camera_info_yaml(camera: Camera, R_rect: np.ndarray | None = None, P_rect: np.ndarray | None = None,
                     name: str = "camera") -> str:
    """A ROS ``sensor_msgs/CameraInfo`` calibration YAML (camera_calibration_parsers format).

    ``plumb_bob`` for 4/5 distortion coefficients, ``rational_polynomial`` for 8 (more are
    truncated to 8 with a note, ROS has no model for them)."""
    d = camera.dist.reshape(-1)
    if d.size <= 5:
        model, coeffs = "plumb_bob", np.concatenate([d, np.zeros(5 - d.size)])
    else:
        model, coeffs = "rational_polynomial", d[:8]
    R_rect = np.eye(3) if R_rect is None else np.asarray(R_rect, float)
    P_rect = np.hstack([camera.K, np.zeros((3, 1))]) if P_rect is None else np.asarray(P_rect, float)

    def mat(key: str, a: np.ndarray) -> str:
        a = np.atleast_2d(a)
        vals = ", ".join(repr(float(v)) for v in a.ravel())
        return f"{key}:\n  rows: {a.shape[0]}\n  cols: {a.shape[1]}\n  data: [{vals}]\n"

    w, h = camera.image_size
    return (f"image_width: {w}\nimage_height: {h}\ncamera_name: {name}\n"
            + mat("camera_matrix", camera.K) + f"distortion_model: {model}\n"
            + mat("distortion_coefficients", coeffs.reshape(1, -1))
            + mat("rectification_matrix", R_rect) + mat("projection_matrix", P_rect))


def camera_info_texts(rig: StereoRig) -> tuple[str, str]:
    """Both cameras as ROS camera_info YAML text (with the rig's rectification): (left, right)."""
    rect = dict(rig.rectification) if all(k in rig.rectification for k in RECT_KEYS) \
        else rectification_products(rig)
    return (camera_info_yaml(rig.left, rect["R1"], rect["P1"], "left"),
            camera_info_yaml(rig.right, rect["R2"], rect["P2"], "right"))


def save_camera_info(rig: StereoRig, left_path: str | os.PathLike[str],
                     right_path: str | os.PathLike[str]) -> None:
    """Write both cameras as ROS camera_info YAML (with the rig's rectification): both or neither."""
    left, right = camera_info_texts(rig)
    atomic_write_many([(left_path, left.encode("utf-8")), (right_path, right.encode("utf-8"))])
