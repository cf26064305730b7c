"""A stereo rig from given numbers: intrinsics + distortion per camera and R, T between them.

Many tools export a calibration as numbers rather than as a rig file. This module reads them
from

- plain-text matrices: numbers separated by spaces, commas, semicolons or brackets, optionally in
  named blocks ``NAME = [ ... ]`` (the way OpenCV prints a ``cv::Mat``; e.g. ``R = [..] T = [..]``);
- OpenCV FileStorage YAML and JSON with the rig keys ``M1 D1 M2 D2 R T`` (and optionally
  ``image_width``/``image_height``), or per-camera files with ``cameraMatrix``/``camera_matrix``/
  ``K`` and ``distCoeffs``/``distortion_coefficients``/``D``;

checks them (shapes, finite values, R a proper rotation, the principal point inside the image, a
given E or F consistent with R and T) and derives E, F and the rectification
(:func:`calibration.rig_io.rig_to_dict` writes them). Lengths are in the unit of T.
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Mapping
from pathlib import Path

import cv2
import numpy as np
from trajsig.calibration.rig import Camera, RigError, StereoRig

from trajsig._fileio import not_regular_reason

#: Accepted key spellings per role (first found wins), case-sensitive as tools write them.
KEY_ALIASES: dict[str, tuple[str, ...]] = {
    "K": ("M", "K", "cameraMatrix", "camera_matrix", "intrinsics", "intrinsic_matrix", "mtx"),
    "D": ("D", "dist", "distCoeffs", "distortion_coefficients", "distortion"),
    "R": ("R", "rotation"),
    "T": ("T", "translation", "t"),
}

#: Largest |RᵀR − I| accepted (matrices printed with few digits); R is then projected onto SO(3).
ROTATION_TOL = 1e-3

_NUMBER = re.compile(r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?|[-+]?(?:nan|inf)", re.IGNORECASE)
_NAMED = re.compile(r"(?m)^\s*([A-Za-z_][A-Za-z0-9_]*)\s*[=:]")


def parse_numbers(text: str, what: str = "matrix") -> np.ndarray:
    """All numbers in ``text`` as a flat float64 array (no eval).

    Raises
    ------
    RigError
        When ``text`` holds something that is neither a number nor a separator.
    """
    rest = _NUMBER.sub(" ", text)
    junk = re.sub(r"[\s,;\[\]()]+", "", rest)
    if junk:
        raise RigError(f"{what}: unexpected text {junk[:20]!r} among the numbers")
    return np.array([float(m) for m in _NUMBER.findall(text)], dtype=np.float64)


def parse_named_matrices(text: str, what: str = "text") -> dict[str, np.ndarray]:
    """Named blocks ``NAME = [numbers]`` of ``text`` (flat float64 arrays); {} if none are named."""
    marks = list(_NAMED.finditer(text))
    out = {}
    for i, m in enumerate(marks):
        end = marks[i + 1].start() if i + 1 < len(marks) else len(text)
        out[m.group(1)] = parse_numbers(text[m.end():end], f"{what}: {m.group(1)}")
    return out


def _read_yaml(path: Path) -> dict[str, object]:
    text = path.read_text(encoding="utf-8-sig")
    if not text.lstrip().startswith("%YAML"):
        text = "%YAML:1.0\n---\n" + text
    try:
        fs = cv2.FileStorage(text, cv2.FILE_STORAGE_READ | cv2.FILE_STORAGE_MEMORY)
    except (cv2.error, SystemError):
        raise RigError(f"{path}: not a readable OpenCV FileStorage YAML file") from None
    try:
        if not fs.isOpened():
            raise RigError(f"{path}: not a readable OpenCV FileStorage YAML file")
        d: dict[str, object] = {}
        for k in fs.root().keys():  # noqa: SIM118 (cv2.FileNode is not iterable)
            node = fs.getNode(k)
            if node.isMap():
                m = node.mat()
                if m is None and not node.getNode("data").empty():     # ROS: rows/cols/data
                    dn = node.getNode("data")
                    m = np.array([dn.at(i).real() for i in range(dn.size())])
                if m is not None:
                    d[k] = np.asarray(m, dtype=np.float64)
            elif node.isSeq():
                d[k] = np.array([node.at(i).real() for i in range(node.size())])
            elif node.isReal() or node.isInt():
                d[k] = node.real()
        return d
    except (cv2.error, SystemError):
        raise RigError(f"{path}: malformed OpenCV FileStorage YAML") from None
    finally:
        fs.release()


def read_numbers_file(path: str | Path) -> dict[str, object]:
    """Keys and values of a calibration file: YAML/YML (OpenCV FileStorage), JSON, or plain text.

    A plain-text file with unnamed numbers is returned as ``{"": array}``.
    """
    p = Path(path)
    why = not_regular_reason(p)
    if why is not None:
        raise RigError(f"{p}: {why}")
    try:
        text = p.read_text(encoding="utf-8-sig")  # a UTF-8 BOM (some editors write one) is dropped
    except UnicodeDecodeError:
        raise RigError(f"{p}: not a text file") from None
    suf = p.suffix.lower()
    if suf in (".yaml", ".yml"):
        return _read_yaml(p)
    if suf == ".json":
        try:
            d = json.loads(text)
        except json.JSONDecodeError as e:
            raise RigError(f"{p}: not valid JSON ({e.msg})") from None
        if not isinstance(d, dict):
            raise RigError(f"{p}: calibration JSON must be an object")
        return d
    named = parse_named_matrices(text, str(p))
    return named if named else {"": parse_numbers(text, str(p))}


def pick(d: Mapping[str, object], role: str, suffix: str = "") -> object | None:
    """The value of the first alias of ``role`` (+ ``suffix``, e.g. "1") present in ``d``."""
    for k in KEY_ALIASES[role]:
        if k + suffix in d and d[k + suffix] is not None:
            return d[k + suffix]
    return None


def _array(value: object, name: str) -> np.ndarray:
    try:
        a = np.asarray(value, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):
        raise RigError(f"{name} is not a list of numbers") from None
    if not np.all(np.isfinite(a)):
        raise RigError(f"{name} contains NaN or infinite values")
    return a


def check_camera(K: object, D: object, size: tuple[int, int], name: str) -> Camera:
    """A :class:`Camera` from a 3x3 ``K``, distortion ``D`` and (width, height); checked."""
    k = _array(K, f"{name} intrinsics")
    if k.size != 9:
        raise RigError(f"{name} intrinsics must be 3x3 (9 numbers), got {k.size}")
    k = k.reshape(3, 3)
    if abs(k[1, 0]) + abs(k[2, 0]) + abs(k[2, 1]) > 1e-9 or k[2, 2] != 1.0:
        raise RigError(f"{name} intrinsics must be [[fx, s, cx], [0, fy, cy], [0, 0, 1]]")
    d = _array(D, f"{name} distortion")
    if d.size not in (4, 5, 8, 12, 14):
        raise RigError(f"{name} distortion must have 4, 5, 8, 12 or 14 coefficients, got {d.size}")
    w, h = size
    if not (0 < k[0, 2] < w and 0 < k[1, 2] < h):
        raise RigError(f"{name} principal point ({k[0, 2]:.1f}, {k[1, 2]:.1f}) lies outside the {w}x{h} "
                       "image (wrong image size or intrinsics)")
    try:
        return Camera(k, d, (w, h))
    except RigError as e:
        raise RigError(f"{name}: {e}") from None


def check_rotation(R: object) -> np.ndarray:
    """(3, 3) proper rotation from ``R`` (9 numbers, or 3 as a Rodrigues vector), projected onto
    SO(3) when within :data:`ROTATION_TOL`; raises :class:`RigError` otherwise."""
    r = _array(R, "R")
    if r.size == 3:
        r = cv2.Rodrigues(r.reshape(3, 1))[0].reshape(-1)
    if r.size != 9:
        raise RigError(f"R must be 3x3 (9 numbers) or a Rodrigues vector (3), got {r.size}")
    r = r.reshape(3, 3)
    dev = float(np.abs(r.T @ r - np.eye(3)).max())
    if dev > ROTATION_TOL or np.linalg.det(r) <= 0:
        raise RigError(f"R is not a rotation matrix (|R^T R - I| = {dev:.2g}, det = {np.linalg.det(r):.3g})")
    u, _, vt = np.linalg.svd(r)
    return u @ vt


def check_translation(T: object) -> np.ndarray:
    """(3,) finite, non-zero baseline vector."""
    t = _array(T, "T")
    if t.size != 3:
        raise RigError(f"T must have 3 numbers, got {t.size}")
    if np.linalg.norm(t) == 0:
        raise RigError("T is zero (the two cameras cannot be at the same place)")
    return t


def _check_given(rig: StereoRig, given: Mapping[str, object]) -> None:
    """A given E or F must match the one derived from R, T (up to scale and sign)."""
    for key, derived in (("E", rig.E), ("F", rig.F)):
        if given.get(key) is None:
            continue
        g = _array(given[key], key)
        if g.size != 9:
            raise RigError(f"{key} must be 3x3, got {g.size} numbers")
        a, b = g / np.linalg.norm(g), derived.reshape(-1) / np.linalg.norm(derived)
        if min(np.linalg.norm(a - b), np.linalg.norm(a + b)) > 1e-2:
            raise RigError(f"the given {key} does not match R and T (relative difference "
                           f"{min(np.linalg.norm(a - b), np.linalg.norm(a + b)):.2g}); check the inputs")


def build_rig(values: Mapping[str, object], size_left: tuple[int, int] | None = None,
              size_right: tuple[int, int] | None = None, square_size: float = 1.0) -> StereoRig:
    """A checked :class:`StereoRig` from keys ``M1 D1 M2 D2 R T`` (aliases of :data:`KEY_ALIASES`).

    Parameters
    ----------
    values : mapping
        Calibration values (arrays or nested lists); optional ``image_width``/``image_height``
        (and ``image_width2``/``image_height2``), ``E``, ``F`` (checked against R, T), ``rms``.
    size_left, size_right : (width, height), optional
        Image sizes (px); override the file's. The right defaults to the left.
    square_size : float
        Length unit note stored in the rig (the unit of T).

    Raises
    ------
    RigError
        Missing values, wrong shapes, NaN, a non-rotation R, an inconsistent E/F or image size.
    """
    missing = [n for n, role, s in (("M1", "K", "1"), ("D1", "D", "1"), ("M2", "K", "2"), ("D2", "D", "2"),
                                    ("R", "R", ""), ("T", "T", "")) if pick(values, role, s) is None]
    if missing:
        raise RigError(f"missing {', '.join(missing)}")
    if size_left is None:
        if values.get("image_width") is None or values.get("image_height") is None:
            raise RigError("the image size is not in the inputs; give --size WIDTHxHEIGHT")
        size_left = (int(values["image_width"]), int(values["image_height"]))
    if size_right is None:
        w2, h2 = values.get("image_width2"), values.get("image_height2")
        size_right = (int(w2), int(h2)) if w2 is not None and h2 is not None else size_left
    left = check_camera(pick(values, "K", "1"), pick(values, "D", "1"), size_left, "left camera")
    right = check_camera(pick(values, "K", "2"), pick(values, "D", "2"), size_right, "right camera")
    R, T = check_rotation(pick(values, "R")), check_translation(pick(values, "T"))
    rms = values.get("rms")
    rig = StereoRig(left, right, R, T, square_size=float(square_size),
                    rms=math.nan if rms is None else float(rms))
    _check_given(rig, values)
    return rig
