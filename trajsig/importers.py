"""Importers for real third-party trajectory recordings, and the manifest CSV.

Two datasets (see ``../shared/data/README.md`` for origin, terms and citations):

* **Auslan PowerGlove** (UCI "Australian Sign Language signs", M. W. Kadous 1995/1999):
  ``SESSION/SIGNn.sign``, one comma-separated line per frame, the first three fields the right
  hand's x, y, z (x, y roughly metres, z non-linear; all quantised to 1/128). The class is the
  file name without its trailing digits; files named ``cal…`` are calibration gestures and are
  skipped unless asked for; empty files are skipped. The ultrasound position has occasional
  spikes and dropouts: each coordinate is median-filtered (kernel 5 by default, edges repeated).
  The glove's sample rate is not documented; t = frame / ``rate_hz`` with 25 Hz by default.
  The 15th field (receiver status, ``0x3F`` = all receivers heard all emitters) is kept as the
  0/1 column ``receivers_ok``; samples are not dropped for it (the median filter handles the
  occasional bad frame).
* **MSR Action3D, Real3D skeletons** (Li, Zhang, Liu, CVPR-W 2010): ``aAA_sSS_eEE_skeleton3D.txt``,
  whitespace text, 20 rows (joints) of ``x y z c`` per frame, metres in the depth sensor's frame.
  The right hand is joint 12 (0-based). t = frame / 15 Hz. Frames in which the joint is exactly
  (0, 0, 0) are tracking failures and become lost (NaN) samples; all-zero files are skipped.
  The joint's confidence is kept as the column ``confidence``.

Each importer writes one trajectory CSV per recording and a manifest CSV with the columns
``path,label,subject`` (paths relative to the manifest's folder) followed by optional columns
(``session``, ``repetition``, ``source``, ``frames``, ``up``). ``up`` is the sensor's up
direction in the trajectory's coordinates as ``"X Y Z"`` (both datasets: ``0 1 0``, +y up), read
by ``learn``/``classify`` for recognition invariant to turns about the vertical.
"""

from __future__ import annotations

import csv
import io
import os
import re
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.ndimage import median_filter

from trajsig.signature.atomic import atomic_write_text
from trajsig.signature.errors import FileFormatError, InputError
from trajsig.signature.trajectory import Trajectory
from trajsig.signature.trajectory_io import read_text_file, save_trajectory

AUSLAN_RATE_HZ = 25.0
MSR_RATE_HZ = 15.0
MSR_RIGHT_HAND = 12
MSR_JOINTS = 20
MSR_ACTIONS = {
    1: "high arm wave", 2: "horizontal arm wave", 3: "hammer", 4: "hand catch", 5: "forward punch",
    6: "high throw", 7: "draw x", 8: "draw tick", 9: "draw circle", 10: "hand clap",
    11: "two hand wave", 12: "side boxing", 13: "bend", 14: "forward kick", 15: "side kick",
    16: "jogging", 17: "tennis swing", 18: "tennis serve", 19: "golf swing", 20: "pick up and throw",
}
MANIFEST_COLUMNS = ("path", "label", "subject")
SENSOR_UP = {"auslan": "0 1 0", "msr": "0 1 0"}
"""Up direction of each dataset's sensor frame (manifest column ``up``)."""
_MSR_NAME = re.compile(r"^a(\d+)_s(\d+)_e(\d+)_skeleton3D\.txt$")


class EmptyRecordingError(InputError):
    """A recording without usable samples (an empty Auslan file, an all-zero MSR file)."""


# --------------------------------------------------------------------------------------------
# manifest
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class ManifestEntry:
    """One row of a manifest: a trajectory file with its class label and subject.

    ``path`` is as written in the manifest (relative to the manifest's folder unless absolute);
    :meth:`resolve` gives the file to open. ``extra`` holds any further columns.
    """

    path: str
    label: str
    subject: str = ""
    extra: dict[str, str] = field(default_factory=dict)
    base: Path = Path(".")

    def resolve(self) -> Path:
        p = Path(self.path)
        return p if p.is_absolute() else self.base / p


def manifest_text(entries: Iterable[ManifestEntry], extra_columns: Sequence[str] = ()) -> str:
    """CSV text of a manifest: ``path,label,subject`` then ``extra_columns``."""
    out = io.StringIO()
    w = csv.writer(out, lineterminator="\n")
    w.writerow([*MANIFEST_COLUMNS, *extra_columns])
    for e in entries:
        w.writerow([e.path, e.label, e.subject, *(e.extra.get(c, "") for c in extra_columns)])
    return out.getvalue()


def write_manifest(entries: Iterable[ManifestEntry], path: str | os.PathLike[str],
                   extra_columns: Sequence[str] = ()) -> None:
    """Write a manifest CSV atomically."""
    atomic_write_text(path, manifest_text(entries, extra_columns))


def read_manifest(path: str | os.PathLike[str], *, require_label: bool = True,
                  check_files: bool = True, allow_outside: bool = False) -> list[ManifestEntry]:
    """Read a manifest CSV (header with at least ``path``; ``label`` required unless told).

    Raises :class:`FileFormatError` naming the file for a missing header or column, an empty
    manifest, or (``check_files``) rows whose trajectory file does not exist. Unless
    ``allow_outside``, every path must lie inside the manifest's folder once ``..`` and symlinks
    are resolved (docs/safety.md: a manifest from elsewhere cannot make a command read
    ``../../etc/shadow``). Errors never quote the files' contents.
    """
    p = Path(path)
    text = read_text_file(p, "manifest file")
    rows = [r for r in csv.reader(io.StringIO(text)) if any(c.strip() for c in r)]
    if not rows:
        raise FileFormatError(f"{p}: empty manifest (expected a header path,label,subject)")
    header = [h.strip() for h in rows[0]]
    need = ["path", "label"] if require_label else ["path"]
    missing = [c for c in need if c not in header]
    if missing:
        raise FileFormatError(f"{p}: manifest header lacks column(s) {','.join(missing)} "
                              f"(expected a header line path,label,subject)")
    if len(rows) < 2:
        raise FileFormatError(f"{p}: manifest lists no trajectories")
    base = p.resolve().parent
    entries = []
    for i, row in enumerate(rows[1:]):
        if len(row) != len(header):
            raise FileFormatError(f"{p}: line {i + 2}: {len(row)} fields, header has {len(header)}")
        d = {h: c.strip() for h, c in zip(header, row, strict=True)}
        if not d["path"]:
            raise FileFormatError(f"{p}: line {i + 2}: empty path")
        label = d.pop("label", "")
        if require_label and not label:
            raise FileFormatError(f"{p}: line {i + 2}: empty label")
        entries.append(ManifestEntry(path=d.pop("path"), label=label, subject=d.pop("subject", ""),
                                     extra=d, base=base))
    if not allow_outside:
        root = os.path.realpath(base)
        for i, e in enumerate(entries):
            real = os.path.realpath(e.resolve())
            if os.path.commonpath([root, real]) != root:
                raise FileFormatError(
                    f"{p}: line {i + 2}: path {e.path!r} leaves the manifest's folder; pass "
                    f"--allow-outside-paths to read files outside it")
    if check_files:
        absent = [e for e in entries if not e.resolve().is_file()]
        if absent:
            more = f" and {len(absent) - 1} more" if len(absent) > 1 else ""
            raise FileFormatError(f"{p}: manifest points at missing file {absent[0].resolve()}{more}")
    return entries


# --------------------------------------------------------------------------------------------
# Auslan PowerGlove
# --------------------------------------------------------------------------------------------
def auslan_label(path: str | os.PathLike[str]) -> str:
    """The sign of an Auslan file: the file name without extension and trailing digits."""
    return re.sub(r"\d+$", "", Path(path).stem)


def read_auslan_sign(path: str | os.PathLike[str], *, rate_hz: float = AUSLAN_RATE_HZ,
                     median_kernel: int = 5) -> Trajectory:
    """Read one Auslan ``.sign`` file as a right-hand trajectory.

    Returns a :class:`Trajectory` with t = frame / ``rate_hz`` (s), xyz (N, 3) the glove's
    x, y, z median-filtered over ``median_kernel`` frames (1 = raw), and the columns ``frame``
    and ``receivers_ok``. Raises :class:`EmptyRecordingError` for an empty file and
    :class:`FileFormatError` for a malformed one.
    """
    p = Path(path)
    if rate_hz <= 0:
        raise InputError(f"rate_hz must be positive, got {rate_hz}")
    if median_kernel < 1 or median_kernel % 2 == 0:
        raise InputError(f"median kernel must be a positive odd number, got {median_kernel}")
    try:
        text = p.read_text(encoding="ascii")
    except (OSError, UnicodeDecodeError) as e:
        raise FileFormatError(f"{p}: cannot read: {e}") from None
    lines = [ln for ln in text.splitlines() if ln.strip()]
    if not lines:
        raise EmptyRecordingError(f"{p}: empty recording")
    xyz = np.empty((len(lines), 3))
    ok = np.ones(len(lines))
    for i, ln in enumerate(lines):
        fields = [f.strip() for f in ln.split(",")]
        if len(fields) < 3:
            raise FileFormatError(f"{p}: line {i + 1}: expected at least 3 comma-separated fields")
        try:
            xyz[i] = [float(f) for f in fields[:3]]
        except ValueError:
            raise FileFormatError(f"{p}: line {i + 1}: x, y, z are not numbers") from None
        if len(fields) >= 15:
            try:
                ok[i] = float(int(fields[14], 16) == 0x3F)
            except ValueError:
                raise FileFormatError(f"{p}: line {i + 1}: receiver field {fields[14]!r} "
                                      "is not hexadecimal") from None
    if not np.all(np.isfinite(xyz)):
        raise FileFormatError(f"{p}: non-finite coordinates")
    if median_kernel > 1:
        xyz = median_filter(xyz, size=(median_kernel, 1), mode="nearest")
    n = xyz.shape[0]
    return Trajectory(np.arange(n) / rate_hz, xyz,
                      {"frame": np.arange(n, dtype=np.float64), "receivers_ok": ok})


def iter_auslan(root: str | os.PathLike[str], *, include_calibration: bool = False
                ) -> Iterator[tuple[Path, str, str, str]]:
    """Yield ``(file, label, subject, session)`` for the ``.sign`` files under ``root``.

    ``root`` is the dataset folder (holding ``adam1``, ``john2``, ... session folders) or one
    session folder. The subject is the session name without trailing digits.
    """
    r = Path(root)
    if not r.is_dir():
        raise InputError(f"{r}: not a folder")
    files = sorted(r.glob("*.sign")) + sorted(r.glob("*/*.sign"))
    if not files:
        raise InputError(f"{r}: no Auslan .sign files (expected SESSION/SIGNn.sign)")
    for f in files:
        label = auslan_label(f)
        if not include_calibration and label.lower().startswith("cal"):
            continue
        session = f.parent.name
        yield f, label, re.sub(r"\d+$", "", session), session


# --------------------------------------------------------------------------------------------
# MSR Action3D
# --------------------------------------------------------------------------------------------
def read_msr_skeleton(path: str | os.PathLike[str], *, joint: int = MSR_RIGHT_HAND,
                      rate_hz: float = MSR_RATE_HZ) -> Trajectory:
    """Read one MSR Action3D Real3D skeleton file as the trajectory of one joint.

    Returns a :class:`Trajectory` with t = frame / ``rate_hz`` (s), xyz (N, 3) in metres in the
    sensor frame (frames with the joint at exactly (0, 0, 0) lost = NaN) and the columns
    ``frame`` and ``confidence``. Raises :class:`EmptyRecordingError` for an empty or all-zero
    file and :class:`FileFormatError` for a malformed one.
    """
    p = Path(path)
    if not 0 <= joint < MSR_JOINTS:
        raise InputError(f"joint must be in 0..{MSR_JOINTS - 1}, got {joint}")
    if rate_hz <= 0:
        raise InputError(f"rate_hz must be positive, got {rate_hz}")
    try:
        text = p.read_text(encoding="ascii")
    except (OSError, UnicodeDecodeError) as e:
        raise FileFormatError(f"{p}: cannot read: {e}") from None
    try:
        values = np.array(text.split(), dtype=np.float64)
    except ValueError:
        raise FileFormatError(f"{p}: not an MSR skeleton file (non-numeric values)") from None
    if values.size == 0:
        raise EmptyRecordingError(f"{p}: empty recording")
    if values.size % (4 * MSR_JOINTS):
        raise FileFormatError(f"{p}: {values.size} values is not a whole number of "
                              f"{MSR_JOINTS}-joint frames of 4 columns")
    frames = values.reshape(-1, MSR_JOINTS, 4)
    if not np.any(frames[:, :, :3]):
        raise EmptyRecordingError(f"{p}: all-zero recording")
    xyz = frames[:, joint, :3].copy()
    xyz[np.all(xyz == 0.0, axis=1)] = np.nan
    if not np.any(np.isfinite(xyz[:, 0])):
        raise EmptyRecordingError(f"{p}: joint {joint} is never tracked")
    n = xyz.shape[0]
    return Trajectory(np.arange(n) / rate_hz, xyz,
                      {"frame": np.arange(n, dtype=np.float64), "confidence": frames[:, joint, 3]})


def iter_msr(root: str | os.PathLike[str]) -> Iterator[tuple[Path, str, str, str]]:
    """Yield ``(file, label, subject, repetition)`` for the Real3D files under ``root``.

    Labels are ``aNN`` (action number, names in :data:`MSR_ACTIONS`); subjects ``sNN``;
    repetitions ``eNN``.
    """
    r = Path(root)
    if not r.is_dir():
        raise InputError(f"{r}: not a folder")
    files = sorted(f for f in r.iterdir() if _MSR_NAME.match(f.name))
    if not files:
        raise InputError(f"{r}: no MSR Action3D files (expected aAA_sSS_eEE_skeleton3D.txt)")
    for f in files:
        m = _MSR_NAME.match(f.name)
        assert m is not None
        yield f, f"a{int(m.group(1)):02d}", f"s{int(m.group(2)):02d}", f"e{int(m.group(3)):02d}"


# --------------------------------------------------------------------------------------------
# whole datasets
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class ImportReport:
    """What an import wrote: the manifest, its entries and the skipped files with reasons."""

    manifest: Path
    entries: tuple[ManifestEntry, ...]
    skipped: tuple[tuple[Path, str], ...]


def planned_outputs(kind: str, src: str | os.PathLike[str], out_dir: str | os.PathLike[str],
                    **options: object) -> list[Path]:
    """The files an import would write (for overwrite checks before any work)."""
    out = Path(out_dir)
    items = _items(kind, src, options)
    return [out / "manifest.csv", *(out / rel for _, rel, *_ in items)]


def _items(kind: str, src: str | os.PathLike[str], options: dict[str, object]
           ) -> list[tuple[Path, str, str, str, dict[str, str]]]:
    """(source file, output relative path, label, subject, extra columns) per recording."""
    if kind == "auslan":
        inc = bool(options.get("include_calibration", False))
        return [(f, f"{session}/{f.stem}.csv", label, subject, {"session": session})
                for f, label, subject, session in iter_auslan(src, include_calibration=inc)]
    if kind == "msr":
        return [(f, f"{f.name.removesuffix('_skeleton3D.txt')}.csv", label, subject,
                 {"repetition": rep}) for f, label, subject, rep in iter_msr(src)]
    raise InputError(f"unknown dataset kind {kind!r} (expected auslan or msr)")


def import_dataset(kind: str, src: str | os.PathLike[str], out_dir: str | os.PathLike[str], *,
                   rate_hz: float | None = None, median_kernel: int = 5,
                   joint: int = MSR_RIGHT_HAND, include_calibration: bool = False,
                   progress: Callable[[Iterable[object]], Iterable[object]] | None = None
                   ) -> ImportReport:
    """Convert a dataset folder into trajectory CSVs under ``out_dir`` plus ``manifest.csv``.

    ``kind`` is ``"auslan"`` or ``"msr"``. Empty recordings are skipped and listed in the
    report; a malformed file raises :class:`FileFormatError`. ``progress`` wraps the loop
    (for example ``tqdm``). The manifest is written last, so a crash leaves no manifest.
    """
    out = Path(out_dir)
    items = _items(kind, src, {"include_calibration": include_calibration})
    loop: Iterable[object] = items if progress is None else progress(items)
    entries: list[ManifestEntry] = []
    skipped: list[tuple[Path, str]] = []
    for f, rel, label, subject, extra in loop:  # type: ignore[misc]
        try:
            if kind == "auslan":
                traj = read_auslan_sign(f, rate_hz=rate_hz or AUSLAN_RATE_HZ, median_kernel=median_kernel)
            else:
                traj = read_msr_skeleton(f, joint=joint, rate_hz=rate_hz or MSR_RATE_HZ)
        except EmptyRecordingError as e:
            skipped.append((f, str(e).split(": ", 1)[-1]))
            continue
        save_trajectory(traj, out / rel)
        entries.append(ManifestEntry(path=rel, label=label, subject=subject,
                                     extra={**extra, "source": str(f), "frames": str(len(traj)),
                                            "up": SENSOR_UP[kind]},
                                     base=out.resolve()))
    if not entries:
        raise InputError(f"{src}: no usable recordings ({len(skipped)} skipped)")
    extra_cols = ("session" if kind == "auslan" else "repetition", "source", "frames", "up")
    manifest = out / "manifest.csv"
    write_manifest(entries, manifest, extra_cols)
    return ImportReport(manifest=manifest, entries=tuple(entries), skipped=tuple(skipped))
