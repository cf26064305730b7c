"""Hostile cases that need a process of their own (issue 17): SIGTERM during a staged output
(cleans up like Ctrl-C), stale staging folders of a SIGKILLed run, memory-hungry requests under
a 4 GB address-space limit (refused before allocating), two writers to one new path."""

from __future__ import annotations

import os
import resource
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest
from hostile_support import helix
from trajsig.signature.estimation.describe import describe
from trajsig.signature.signature_io import save_signature

from trajsig._fileio import (
    OutputError,
    atomic_path,
    atomic_write_text,
    output_policy,
    staged_dir,
    stale_partial_files,
    stale_partials,
)

ENV = {**os.environ, "PYTHONUNBUFFERED": "1"}


def _python(code: str, *args: str, limit_as: int | None = None, **kw) -> subprocess.Popen:
    def pre() -> None:
        if limit_as is not None:
            resource.setrlimit(resource.RLIMIT_AS, (limit_as, limit_as))
    return subprocess.Popen([sys.executable, "-c", textwrap.dedent(code), *args], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=ENV, preexec_fn=pre, **kw)


SLOW_IMPORT = """
import sys, time
from pathlib import Path
import trajsig.commands.import_data as cmd
from trajsig.cli import main

def slow(kind, src, out, **kw):  # the real importer's first file, then a long wait
    (Path(out) / "a.csv").write_text("t,x,y,z\\n")
    print("READY", flush=True)
    time.sleep(60)

cmd.import_dataset = slow
sys.exit(main(["import", "msr", sys.argv[1], "--out", sys.argv[2]]))
"""


def _msr_src(tmp_path: Path) -> Path:
    src = tmp_path / "src"
    src.mkdir()
    (src / "a01_s01_e01_skeleton3D.txt").write_text("0 0 0 0\n" * 20)
    return src


def test_sigterm_during_staged_output_leaves_nothing(tmp_path):
    src = _msr_src(tmp_path)
    out = tmp_path / "out"
    p = _python(SLOW_IMPORT, str(src), str(out))
    assert p.stdout.readline().strip() == "READY"
    assert [x.name for x in tmp_path.iterdir() if x.name.endswith(".partial")], "staging folder expected"
    p.send_signal(signal.SIGTERM)
    _, err = p.communicate(timeout=60)
    assert p.returncode == 128 + signal.SIGTERM, err
    assert err.strip().splitlines()[-1] == "trajsig import: terminated"
    assert sorted(x.name for x in tmp_path.iterdir()) == ["src"]  # no out, no .partial


def test_sigkilled_run_leaves_a_staging_folder_the_next_run_removes(tmp_path):
    src = _msr_src(tmp_path)
    out = tmp_path / "out"
    p = _python(SLOW_IMPORT, str(src), str(out))
    assert p.stdout.readline().strip() == "READY"
    p.kill()
    p.communicate(timeout=60)
    left = [x for x in tmp_path.iterdir() if x.name.endswith(".partial")]
    assert len(left) == 1 and stale_partials(out) == left
    with staged_dir(out, replace=False) as tmp:
        (tmp / "b.csv").write_text("x")
    assert sorted(x.name for x in tmp_path.iterdir()) == ["out", "src"]
    assert [x.name for x in out.iterdir()] == ["b.csv"]


def test_live_staging_folder_is_not_stale(tmp_path):
    out = tmp_path / "out"
    with staged_dir(out, replace=False) as tmp:
        assert tmp.exists() and stale_partials(out) == []  # ours: this process is alive


KILLED_WRITE = """
import sys, time
import trajsig._fileio as fio
from trajsig.cli import main

def hang(tmp, target):  # the output is complete in its temporary file: wait there to be killed
    print("READY", flush=True)
    time.sleep(60)

fio._commit = hang
sys.exit(main(["smooth", sys.argv[1], "-o", sys.argv[2], "--method", "moving-average"]))
"""


def test_sigkilled_single_file_write_leftover_is_removed_by_the_next_write(tmp_path):
    """A writer SIGKILLed before its rename leaves ``.NAME.PID.XXXX.partial.csv``; the next write
    to that output (a new process) removes it, and nothing else: not a look-alike without a PID,
    not one whose PID runs, not a symlink, not another output's."""
    from hostile_support import helix
    from trajsig.signature.trajectory_io import save_trajectory

    src, out = tmp_path / "traj.csv", tmp_path / "out.csv"
    save_trajectory(helix(), src)
    p = _python(KILLED_WRITE, str(src), str(out))
    assert p.stdout.readline().strip() == "READY"
    p.kill()
    p.communicate(timeout=60)
    left = [x for x in tmp_path.iterdir() if x.name.endswith(".partial.csv")]
    assert len(left) == 1 and left[0].name.startswith(f".out.csv.{p.pid}.") and left[0].stat().st_size > 0
    assert not out.exists()
    decoys = {".out.csv.backup.partial.csv": "user", ".out.csv.1.keep.partial.csv": "pid 1 runs",
              f".other.csv.{p.pid}.abc.partial.csv": "another output"}
    for name, text in decoys.items():
        (tmp_path / name).write_text(text)
    (tmp_path / f".out.csv.{p.pid}.link.partial.csv").symlink_to(src)
    again = _python("import sys; from trajsig.cli import main; sys.exit(main(['smooth', sys.argv[1], "
                    "'-o', sys.argv[2], '--method', 'moving-average']))", str(src), str(out))
    _, err = again.communicate(timeout=120)
    assert again.returncode == 0, err
    assert not left[0].exists() and out.is_file()
    for name, text in decoys.items():
        assert (tmp_path / name).read_text() == text
    assert (tmp_path / f".out.csv.{p.pid}.link.partial.csv").is_symlink()
    assert stale_partial_files(out) == []


def test_live_partial_file_is_not_stale(tmp_path):
    out = tmp_path / "x.csv"
    with atomic_path(out) as tmp:
        tmp.write_text("x")
        assert tmp.name.startswith(f".x.csv.{os.getpid()}.") and stale_partial_files(out) == []


SLOW_RUN = """
import sys, time
import trajsig.pipeline.run as prun
from trajsig.cli import main

real = prun.process_trajectory

def after_tracking(traj, config, **kw):  # tracking done, the recording open: wait to be signalled
    print("READY", flush=True)
    time.sleep(60)
    return real(traj, config, **kw)

prun.process_trajectory = after_tracking
sys.exit(main(["run", *sys.argv[1:]]))
"""


def test_sigterm_during_run_leaves_nothing_and_keeps_every_file(tmp_path):
    """``trajsig run`` on a real (small, rendered) stereo recording, SIGTERMed after tracking while
    its Rerun recording is open: exit 143, 'terminated', no output folder, no staging folder, no
    temporary recording beside the replaced ``--rrd``, every pre-existing file byte-identical."""
    from hostile_support import snapshot
    from trajsig.calibration.rig_io import save_rig
    from trajsig.calibration.synthetic import make_tm765_rig
    from trajsig.capture.hand_scene import HandScene, SceneConfig
    from trajsig.capture.paths import HandPath

    from trajsig.demo import write_videos

    rig = make_tm765_rig(seed=3)
    save_rig(rig, tmp_path / "rig.yaml")
    sc = HandScene(rig, SceneConfig(path=HandPath(shape="loop", duration=0.8, n_strokes=1), n_frames=20,
                                    seed=3))
    left, right = write_videos(sc, tmp_path, 25.0)
    (tmp_path / "old.rrd").write_bytes(b"an older recording, to be replaced only by a complete one")
    before = snapshot(tmp_path)
    p = _python(SLOW_RUN, "--left", str(left), "--right", str(right), "--rig", str(tmp_path / "rig.yaml"),
                "--out", str(tmp_path / "out"), "--rrd", str(tmp_path / "old.rrd"), "--force")
    line = p.stdout.readline().strip()
    assert line == "READY", p.communicate(timeout=60)[1]
    assert any(x.name.endswith(".partial") for x in tmp_path.iterdir())      # the staging folder
    assert any(".partial" in x.name and x.name.startswith(".old.rrd.") for x in tmp_path.iterdir())
    p.send_signal(signal.SIGTERM)
    _, err = p.communicate(timeout=60)
    assert p.returncode == 128 + signal.SIGTERM, err
    assert err.strip().splitlines()[-1] == "trajsig run: terminated"
    assert "Traceback" not in err
    assert snapshot(tmp_path) == before


MEMORY_CASES = """
import sys, io, zipfile
import numpy as np
from trajsig.cli import main
d = sys.argv[1]
big = d + "/big.npz"
with zipfile.ZipFile(big, "w") as zf:
    for k in ("t", "kappa", "kappa_s", "tau", "tau_s"):
        buf = io.BytesIO()
        np.lib.format.write_array_header_1_0(buf, {"descr": "<f8", "fortran_order": False,
                                                 "shape": (10**12,)})
        zf.writestr(k + ".npy", buf.getvalue() + bytes(64))
codes = [
    main(["reproduce", big, "-o", d + "/a.csv"]),
    main(["reproduce", d + "/sig.npz", "-o", d + "/b.csv", "--resample-step", "1e-7"]),
    main(["reproduce", d + "/sig.npz", "-o", d + "/c.npz", "--resample-step", "0.000001"]),
]
print(codes)
"""


def test_memory_hungry_requests_refused_under_4gb(tmp_path):
    save_signature(describe(helix()), tmp_path / "sig.npz")
    p = _python(MEMORY_CASES, str(tmp_path), limit_as=4 * 1024**3)
    out, err = p.communicate(timeout=300)
    assert p.returncode == 0, err
    assert out.strip() == "[1, 1, 1]", (out, err)
    lines = err.strip().splitlines()
    assert len(lines) == 3 and all(ln.startswith("trajsig reproduce: error: ") for ln in lines), err
    assert "truncated or corrupt" in lines[0]
    assert "TRAJSIG_MAX_SAMPLES" in lines[1] and "TRAJSIG_MAX_SAMPLES" in lines[2]
    assert "MemoryError" not in err and "Traceback" not in err
    assert sorted(x.name for x in tmp_path.iterdir()) == ["big.npz", "sig.npz"]


def test_exclusive_creation_in_process(tmp_path):
    """Without --force the final step is exclusive: a file that appeared meanwhile is not replaced."""
    target = tmp_path / "out.csv"
    with output_policy(replace_existing=False):
        with pytest.raises(OutputError, match="appeared while"), atomic_path(target) as tmp:
            tmp.write_text("mine")
            target.write_text("theirs")  # another writer finished first
        assert target.read_text() == "theirs"
        with pytest.raises(OutputError, match="exists; pass --force"):
            atomic_write_text(target, "again")
    assert [x.name for x in tmp_path.iterdir()] == ["out.csv"]  # no temporary left
    with output_policy(replace_existing=True):
        atomic_write_text(target, "forced")
    assert target.read_text() == "forced"
    assert oct(target.stat().st_mode & 0o777) == oct(0o666 & ~_umask())


WRITER = """
import sys, time
from trajsig.cli import main
t0 = float(sys.argv[3])
while time.time() < t0:
    time.sleep(0.001)
sys.exit(main(["describe", sys.argv[1], "-o", sys.argv[2]]))
"""


def test_two_writers_to_one_new_path_never_both_succeed(tmp_path):
    from trajsig.signature.trajectory_io import save_trajectory

    save_trajectory(helix(), tmp_path / "traj.csv")
    wins = []
    for trial in range(3):
        target = tmp_path / f"sig{trial}.npz"
        start = str(time.time() + 8.0)  # both start together, after their imports
        ps = [_python(WRITER, str(tmp_path / "traj.csv"), str(target), start) for _ in range(2)]
        codes = [p.wait(timeout=300) for p in ps]
        errs = [p.stderr.read() for p in ps]
        assert sorted(codes) == [0, 1], (codes, errs)
        loser = errs[codes.index(1)].strip().splitlines()[-1]
        assert loser.startswith("trajsig describe: error: output") and (
            "exists" in loser or "appeared while" in loser), loser
        wins.append(codes)
        assert np.load(target)["t"].shape == (80,)
    leftovers = [x.name for x in tmp_path.iterdir() if x.name.startswith(".")]
    assert leftovers == []


def _umask() -> int:
    m = os.umask(0o022)
    os.umask(m)
    return m


def test_rig_files_get_the_common_mode(tmp_path):
    from hostile_support import RIG
    from trajsig.calibration.rig_io import load_rig, rig_from_dict, save_rig

    rig = rig_from_dict(RIG, "test")
    for name in ("r.yaml", "r.json"):
        save_rig(rig, tmp_path / name)
        assert oct((tmp_path / name).stat().st_mode & 0o777) == oct(0o666 & ~_umask())
        assert np.allclose(load_rig(tmp_path / name).T, [-0.1, 0, 0])


def test_write_error_names_the_users_path(tmp_path):
    """A failing write (here: /dev/full, ENOSPC) names the user's file, not the hidden temporary."""
    from trajsig._fileio import OutputWriteError, atomic_path

    target = tmp_path / "x.csv"
    with pytest.raises(OutputWriteError) as e, atomic_path(target) as tmp:
        raise OSError(28, "No space left on device", str(tmp))
    assert str(target) in str(e.value) and ".partial" not in str(e.value)
    assert list(tmp_path.iterdir()) == []


def test_full_disk_in_a_subprocess(tmp_path):
    """A write onto a full disk (``/dev/full`` as the file system's answer, via a FUSE-free trick:
    RLIMIT_FSIZE) fails as one line and leaves nothing."""
    from trajsig.signature.trajectory_io import save_trajectory

    save_trajectory(helix(4000), tmp_path / "traj.csv")
    code = """
    import resource, signal, sys
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # writes past the limit fail with EFBIG
    resource.setrlimit(resource.RLIMIT_FSIZE, (20000, 20000))
    from trajsig.cli import main
    sys.exit(main(["smooth", sys.argv[1], "-o", sys.argv[2], "--method", "moving-average"]))
    """
    p = _python(code, str(tmp_path / "traj.csv"), str(tmp_path / "out.csv"))
    _, err = p.communicate(timeout=300)
    assert p.returncode == 1, err
    last = err.strip().splitlines()[-1]
    assert last.startswith("trajsig smooth: error: cannot write ") and str(tmp_path / "out.csv") in last, last
    assert sorted(x.name for x in tmp_path.iterdir()) == ["traj.csv"]
