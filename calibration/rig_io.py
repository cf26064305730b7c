"""Rig files: OpenCV FileStorage YAML with the key names of OpenCV's ``stereo_calib`` sample, the
same keys as JSON, and ROS ``camera_info`` YAML export.

Keys (docs/formats.md): ``M1, D1, M2, D2`` (intrinsics, distortion), ``R, T`` (x_right = R x_left + T),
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

from trajsig._fileio import atomic_write_many, atomic_write_text, not_regular_reason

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


MATRIX_SIZES = {"M1": (3, 3), "M2": (3, 3), "R": (3, 3), "T": (3,), "E": (3, 3), "F": (3, 3),
                "R1": (3, 3), "R2": (3, 3), "P1": (3, 4), "P2": (3, 4), "Q": (4, 4)}
"""Shapes of the fixed-size matrix keys (D1, D2: 4, 5, 8, 12 or 14 coefficients)."""
INT_KEYS = ("image_width", "image_height", "image_width2", "image_height2")
FLOAT_KEYS = ("square_size", "rms")
MAX_IMAGE_SIDE = 1 << 16


def _matrix(d: dict, k: str, source: str) -> np.ndarray:
    try:
        a = np.asarray(d[k], dtype=np.float64)
    except (TypeError, ValueError, OverflowError):
        raise RigError(f"{source}: {k} is not a numeric matrix") from None
    if not np.all(np.isfinite(a)):
        raise RigError(f"{source}: {k} has NaN or infinite values")
    want = MATRIX_SIZES.get(k)
    if want is not None:
        if a.size != math.prod(want):
            shape = (f"{want[0]}x{want[1]} ({math.prod(want)} numbers)" if len(want) == 2
                     else f"{want[0]} numbers")
            raise RigError(f"{source}: {k} must be {shape}, got {a.size} numbers")
        a = a.reshape(want)
    return a


def _whole(d: dict, k: str, source: str) -> int:
    v = d[k]
    if isinstance(v, bool) or not isinstance(v, int | float | np.integer | np.floating):
        raise RigError(f"{source}: {k} must be a number of pixels, got {type(v).__name__}")
    if not (math.isfinite(v) and float(v).is_integer() and 1 <= v <= MAX_IMAGE_SIDE):
        raise RigError(f"{source}: {k} must be a whole number of pixels in 1..{MAX_IMAGE_SIDE}, got {v!r}")
    return int(v)


def _real(d: dict, k: str, source: str, default: float) -> float:
    v = d.get(k)
    if v is None:
        return default
    if isinstance(v, bool) or not isinstance(v, int | float | np.integer | np.floating):
        raise RigError(f"{source}: {k} must be a number, got {type(v).__name__}")
    if k == "square_size" and not (math.isfinite(v) and v > 0):
        raise RigError(f"{source}: square_size must be a positive finite number, got {v!r}")
    return float(v)


def rig_from_dict(d: dict, source: str) -> StereoRig:
    """Build a rig from rig-file keys; raises :class:`RigError` naming ``source`` and the key.

    The one schema check of rig files (YAML and JSON): matrices finite and of their shapes,
    intrinsic matrices invertible, image sizes whole positive numbers (768.9 is refused, not
    truncated), scalars real numbers."""
    missing = [k for k in REQUIRED if k not in d or d[k] is None]
    if missing:
        raise RigError(f"{source}: rig file lacks key(s) {', '.join(missing)}")
    arr = {k: _matrix(d, k, source) for k in MATRIX_KEYS if d.get(k) is not None}
    w, h = _whole(d, "image_width", source), _whole(d, "image_height", source)
    w2 = _whole(d, "image_width2", source) if d.get("image_width2") is not None else w
    h2 = _whole(d, "image_height2", source) if d.get("image_height2") is not None else h
    sq = _real(d, "square_size", source, 1.0)
    rms = _real(d, "rms", source, math.nan)
    for k in ("M1", "M2"):
        if np.linalg.cond(arr[k]) > 1e12:
            raise RigError(f"{source}: {k} is singular (not an intrinsic matrix)")
    rect = {k: arr[k] for k in RECT_KEYS if k in arr}
    try:
        left = Camera(arr["M1"], arr["D1"].reshape(-1), (w, h))
        right = Camera(arr["M2"], arr["D2"].reshape(-1), (w2, h2))
        return StereoRig(left, right, arr["R"], arr["T"].reshape(3), square_size=sq, rms=rms,
                         rectification=rect if len(rect) == len(RECT_KEYS) else {})
    except RigError as e:
        raise RigError(f"{source}: {e}") from None
    except np.linalg.LinAlgError as e:
        raise RigError(f"{source}: a rig matrix is singular ({e})") from None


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
    text = _read_rig_text(p)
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


def _no_constant(name: str) -> None:
    raise ValueError(f"{name} is not a number JSON allows")


MAX_RIG_BYTES = 1 << 20
"""A rig file is a few kB; larger files are refused unread."""


def _read_rig_text(p: Path) -> str:
    why = not_regular_reason(p)
    if why is not None:
        raise RigError(f"{p}: rig file not found" if why.startswith("no such")
                       else f"{p}: {why}, not a rig file")
    if p.stat().st_size > MAX_RIG_BYTES:
        raise RigError(f"{p}: {p.stat().st_size} bytes is too large for a rig file")
    try:
        return p.read_text(encoding="utf-8-sig")
    except UnicodeDecodeError:
        raise RigError(f"{p}: not a text rig file") from None
    except OSError as e:
        raise RigError(f"{p}: cannot read: {e.strerror}") from None


def load_rig(path: str | os.PathLike[str]) -> StereoRig:
    """Read a rig file written by :func:`save_rig` (or by OpenCV's ``stereo_calib`` with both
    intrinsics and extrinsics keys in one file). Raises :class:`RigError` with a one-line message."""
    p = Path(path)
    kind = _kind(p)
    if kind == "json":
        text = _read_rig_text(p)
        try:
            d = json.loads(text, parse_constant=_no_constant)
        except json.JSONDecodeError as e:
            raise RigError(f"{p}: not valid JSON (line {e.lineno})") from None
        except ValueError as e:  # Infinity, NaN
            raise RigError(f"{p}: not valid JSON ({e})") from None
        except RecursionError:
            raise RigError(f"{p}: JSON nested too deeply for a rig file") from None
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
