"""``trajsig rig -o rig.yaml [--params FILE ...] [--left-camera FILE --right-camera FILE]
[--M1 M --D1 D --M2 M --D2 D --R R --T T] [--size WxH] [--size-right WxH] [--square LEN]``

Build a rig file from a calibration given as numbers: intrinsics and distortion per camera and
the rotation R and translation T between them (x_right = R x_left + T, T in your length unit).

Inputs (later ones override earlier ones):

- ``--params FILE``: OpenCV FileStorage YAML or JSON with any of ``M1 D1 M2 D2 R T`` (and
  ``image_width``, ``image_height``, ``E``, ``F``), or plain text with named blocks ``R = [...]``;
- ``--left-camera/--right-camera FILE``: one camera each (``cameraMatrix``/``camera_matrix``/``K``,
  ``distCoeffs``/``distortion_coefficients``/``D``; ROS camera_info and OpenCV's calibration
  output work);
- ``--M1 ... --T``: a matrix as a file (plain text, YAML or JSON holding one matrix) or inline
  numbers, e.g. ``--T=-0.2,0,0``. R may be a 3-number Rodrigues vector.

The rig gets E, F and the rectification (R1 R2 P1 P2 Q) derived from these. Inconsistent input
(wrong shapes, NaN, a non-rotation R, a principal point outside the image, an E or F that does not
match R and T, no image size) is refused with a one-line error and nothing is written.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

import numpy as np

from trajsig.calibration.rig import RigError
from trajsig.calibration.rig_build import build_rig, parse_numbers, pick, read_numbers_file
from trajsig.calibration.rig_io import save_rig
from trajsig.cli_common import add_force, check_outputs, positive_float

HELP = "build a rig file from given intrinsics, distortion, R and T (plain text, OpenCV YAML, JSON)"

_MATRICES = ("M1", "D1", "M2", "D2", "R", "T")


def _size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected WIDTHxHEIGHT, got {text!r}") from None
    if w <= 0 or h <= 0:
        raise argparse.ArgumentTypeError(f"image size must be positive, got {text!r}")
    return w, h


def register(sub: Any) -> None:
    p = sub.add_parser("rig", help=HELP, description=__doc__,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("-o", "--output", required=True, metavar="RIG",
                   help="rig file to write (.yaml/.yml or .json)")
    p.add_argument("--params", action="append", default=[], metavar="FILE",
                   help="file with some or all of M1 D1 M2 D2 R T (repeatable)")
    p.add_argument("--left-camera", metavar="FILE", help="left camera intrinsics + distortion file")
    p.add_argument("--right-camera", metavar="FILE", help="right camera intrinsics + distortion file")
    for k in _MATRICES:
        p.add_argument(f"--{k}", metavar="M", help=f"{k}: a matrix file or inline numbers")
    p.add_argument("--size", type=_size, metavar="WxH", help="image size in pixels (if not in the inputs)")
    p.add_argument("--size-right", type=_size, metavar="WxH", help="right image size (default: --size)")
    p.add_argument("--square", type=positive_float, default=1.0, metavar="LEN",
                   help="calibration square size in the unit of T (stored as a note; default 1)")
    add_force(p)
    p.set_defaults(func=run)


def _matrix_arg(key: str, text: str) -> np.ndarray:
    path = Path(text)
    if path.is_file():
        d = read_numbers_file(path)
        arrays = [np.asarray(v, dtype=np.float64) for v in d.values() if isinstance(v, np.ndarray | list)]
        if key in d:
            return np.asarray(d[key], dtype=np.float64)
        if len(arrays) != 1:
            raise RigError(f"--{key} {path}: expected one matrix (or a key {key}), found {len(arrays)}")
        return arrays[0]
    try:
        return parse_numbers(text, f"--{key}")
    except RigError:
        raise RigError(f"--{key}: {text!r} is neither a file nor a list of numbers") from None


def _camera_file(path: str, n: str) -> dict[str, object]:
    d = read_numbers_file(path)
    K, D = pick(d, "K"), pick(d, "D")
    if K is None or D is None:
        raise RigError(f"{path}: no camera matrix and distortion found (keys cameraMatrix/camera_matrix/K "
                       "and distCoeffs/distortion_coefficients/D)")
    out: dict[str, object] = {f"M{n}": K, f"D{n}": D}
    if d.get("image_width") is not None and d.get("image_height") is not None:
        suffix = "" if n == "1" else "2"
        out[f"image_width{suffix}"], out[f"image_height{suffix}"] = d["image_width"], d["image_height"]
    return out


def gather(args: argparse.Namespace) -> dict[str, object]:
    """All calibration values named by the arguments (later inputs override earlier ones)."""
    values: dict[str, object] = {}
    for f in args.params:
        d = read_numbers_file(f)
        if "" in d:
            raise RigError(f"{f}: plain-text params need named blocks (M1 = [...], R = [...], ...)")
        values.update(d)
    if args.left_camera:
        values.update(_camera_file(args.left_camera, "1"))
    if args.right_camera:
        values.update(_camera_file(args.right_camera, "2"))
    for k in _MATRICES:
        if getattr(args, k) is not None:
            values[k] = _matrix_arg(k, getattr(args, k))
    return values


def run(args: argparse.Namespace) -> int:
    inputs = [*args.params, args.left_camera, args.right_camera,
              *(getattr(args, k) for k in _MATRICES if getattr(args, k) and Path(getattr(args, k)).is_file())]
    check_outputs([args.output], inputs=[i for i in inputs if i], force=args.force)
    rig = build_rig(gather(args), args.size, args.size_right or args.size, args.square)
    save_rig(rig, args.output)
    axis_l, axis_r = np.array([0.0, 0.0, 1.0]), rig.R.T @ np.array([0.0, 0.0, 1.0])
    angle = float(np.degrees(np.arccos(np.clip(axis_l @ axis_r, -1.0, 1.0))))
    w, h = rig.left.image_size
    print(f"rig {w}x{h}, baseline {rig.baseline:.6g} (unit of T), {angle:.1f} deg between the optical axes "
          f"-> {args.output}", file=sys.stderr)
    return 0
