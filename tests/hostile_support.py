"""Shared pieces of the hostile-input catalogue (tests/cli/test_hostile_*.py): a work folder of valid
inputs, a byte-exact snapshot of a folder, and a runner that calls ``trajsig.cli.main`` in-process
and checks the rules of issue 17 (non-zero exit, one-line ``trajsig CMD: error:``, no traceback,
nothing new left behind, every pre-existing file byte-identical)."""

from __future__ import annotations

import json
import os
import stat
from pathlib import Path

import numpy as np
from trajsig.signature.estimation.describe import describe
from trajsig.signature.signature_io import save_signature
from trajsig.signature.trajectory import Trajectory
from trajsig.signature.trajectory_io import save_trajectory

from trajsig.cli import main

RIG = {
    "M1": [[800.0, 0, 320], [0, 800, 240], [0, 0, 1]], "D1": [[0.0, 0, 0, 0, 0]],
    "M2": [[800.0, 0, 320], [0, 800, 240], [0, 0, 1]], "D2": [[0.0, 0, 0, 0, 0]],
    "R": [[1.0, 0, 0], [0, 1, 0], [0, 0, 1]], "T": [[-0.1], [0.0], [0.0]],
    "image_width": 640, "image_height": 480, "square_size": 0.025, "rms": 0.2,
}


def helix(n: int = 80, rate: float = 25.0, phase: float = 0.0) -> Trajectory:
    """A helix of radius 0.1 m (analytic, smooth) sampled at ``rate`` Hz."""
    t = np.arange(n) / rate
    a = 2.0 * t + phase
    return Trajectory(t, np.column_stack([0.1 * np.cos(a), 0.1 * np.sin(a), 0.05 * t]))


def make_workdir(d: Path) -> Path:
    """Valid inputs: traj.csv, sig.npz, sig.csv, rig.json, left.avi/right.avi (dummy bytes),
    image folders L/ and R/, a manifest of 4 trajectories in data/."""
    d.mkdir(parents=True, exist_ok=True)
    traj = helix()
    save_trajectory(traj, d / "traj.csv")
    sig = describe(traj)
    save_signature(sig, d / "sig.npz")
    save_signature(sig, d / "sig.csv")
    (d / "rig.json").write_text(json.dumps(RIG), encoding="utf-8")
    (d / "left.avi").write_bytes(b"RIFF" + bytes(60))
    (d / "right.avi").write_bytes(b"RIFF" + bytes(61))
    for side in ("L", "R"):
        (d / side).mkdir(exist_ok=True)
        (d / side / "img0.png").write_bytes(b"\x89PNG" + bytes(20))
    data = d / "data"
    data.mkdir(exist_ok=True)
    rows = ["path,label,subject"]
    for i in range(4):
        save_trajectory(helix(60 + 5 * i, phase=0.3 * i), data / f"h{i}.csv")
        rows.append(f"h{i}.csv,{'ab'[i % 2]},s{i}")
    (data / "manifest.csv").write_text("\n".join(rows) + "\n", encoding="utf-8")
    return d


def snapshot(root: Path) -> dict[str, tuple[int, bytes | str | None]]:
    """``{relative path: (file type bits, content)}`` of everything under ``root`` (regular files'
    bytes, symlink targets; FIFOs and devices are never opened)."""
    out: dict[str, tuple[int, bytes | str | None]] = {}
    for dirpath, dirnames, filenames in os.walk(root):
        for name in dirnames + filenames:
            p = Path(dirpath) / name
            st = os.lstat(p)
            kind = stat.S_IFMT(st.st_mode)
            if stat.S_ISREG(st.st_mode):
                content: bytes | str | None = p.read_bytes()
            elif stat.S_ISLNK(st.st_mode):
                content = os.readlink(p)
            else:
                content = None
            out[str(p.relative_to(root))] = (kind, content)
    return out


def run_cli(capsys, argv: list[str]) -> tuple[int, str, str]:
    """``main(argv)`` in-process: (exit status, stdout, stderr); usage errors' SystemExit too."""
    capsys.readouterr()
    try:
        code = main([str(a) for a in argv])
    except SystemExit as e:
        code = int(e.code or 0)
    out, err = capsys.readouterr()
    return code, out, err


def assert_refused(capsys, root: Path, argv: list[str], expect: str | None = None) -> str:
    """Run ``argv``; assert the rules of a refused hostile input; return the error line."""
    before = snapshot(root)
    code, _out, err = run_cli(capsys, argv)
    cmd = str(argv[0])
    assert code != 0, f"{argv} succeeded"
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert lines, f"{argv}: no message"
    last = lines[-1]
    assert last.startswith(f"trajsig {cmd}: error: "), last
    assert "Traceback" not in err, err
    assert "\x1b" not in err, "raw terminal escape printed"
    after = snapshot(root)
    assert after.keys() == before.keys(), (f"{argv}: files appeared {sorted(after.keys() - before.keys())} "
                                           f"or vanished {sorted(before.keys() - after.keys())}")
    changed = [k for k in before if before[k] != after[k]]
    assert not changed, f"{argv}: changed {changed}"
    if expect is not None:
        assert expect in last, last
    log = os.environ.get("TRAJSIG_HOSTILE_LOG")  # optional: one line per case, for counting/review
    if log:
        with open(log, "a", encoding="utf-8") as fh:
            fh.write(f"{code}\t{last}\n")
    return last
