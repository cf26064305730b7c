"""`trajsig batch` on Dask: manifest checks, per-row bookkeeping, and end to end on a real
LocalCluster (1 and 2 workers) and on a `dask scheduler` + `dask worker` cluster on loopback,
against plain `trajsig run` on the same recordings."""

from __future__ import annotations

import csv
import json
import os
import shutil
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from trajsig.signature.errors import InputError
from trajsig.signature.signature_io import load_signature

from trajsig import batch as tb
from trajsig.cli import main

N_FRAMES = 32
RUN_FLAGS = ["--no-rerun"]


# --- manifest ----------------------------------------------------------------------------------

def _write(path: Path, text: str) -> Path:
    path.write_text(text, encoding="utf-8")
    return path


@pytest.mark.parametrize("text, match", [
    ("", "empty manifest"),
    ("name,left,right\na,l,r\n", "lacks column.*rig"),
    ("name,left,right,rig\n", "lists no recordings"),
    ("name,left,right,rig\na,l,r,g\na,l2,r2,g\n", "duplicate name 'a'"),
    ("name,left,right,rig\n../up,l,r,g\n", "line 2: name '../up' is not a safe folder name"),
    ("name,left,right,rig\n.hidden,l,r,g\n", "not a safe folder name"),
    ("name,left,right,rig\nbatch.csv,l,r,g\n", "not a safe folder name"),
    ("name,left,right,rig\na,l,r\n", "line 2: 3 fields, the header has 4"),
    ("name,left,right,rig\na,,r,g\n", "line 2: empty left"),
    ("name,left,right,rig,status\na,l,r,g,x\n", "'status' is one of batch.csv's own columns"),
])
def test_bad_manifest_is_one_line_error_before_anything_runs(tmp_path: Path, text: str, match: str,
                                                             capsys: pytest.CaptureFixture[str]) -> None:
    m = _write(tmp_path / "m.csv", text)
    with pytest.raises(InputError, match=match):
        tb.read_manifest(m)
    out = tmp_path / "out"
    assert main(["batch", str(m), "--out", str(out)]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("trajsig batch: error: ")
    assert not out.exists()  # nothing ran, nothing written


def test_manifest_paths_relative_to_its_folder_and_carried_columns(tmp_path: Path) -> None:
    (tmp_path / "sub").mkdir()
    m = _write(tmp_path / "sub" / "m.csv", "name,left,right,rig,label,subject\n"
               "t1,v/l.avi,v/r.avi,/abs/rig.yaml,wave,A\nt-2.b,l2,r2,g,,B\n")
    recs = tb.read_manifest(m)
    assert [r.name for r in recs] == ["t1", "t-2.b"]
    assert recs[0].left == str(tmp_path / "sub" / "v" / "l.avi")
    assert recs[0].rig == "/abs/rig.yaml"
    assert recs[0].extra == {"label": "wave", "subject": "A"}
    assert tb.columns(recs)[:8] == ["name", "status", "seconds", "frames", "tracked", "error", "label",
                                    "subject"]


def test_every_run_option_is_a_batch_option() -> None:
    run_dests = {a.dest for a in tb.run_parser()._actions} - tb.PER_ROW_DESTS
    from trajsig.cli import build_parser

    sub = next(a for a in build_parser()._actions if a.dest == "command")
    batch_dests = {a.dest for a in sub.choices["batch"]._actions}
    assert run_dests and run_dests <= batch_dests
    assert not {"left", "right", "rig", "rrd"} & batch_dests
    with pytest.raises(InputError, match=r"unknown trajsig run option.*bogus"):
        tb.run_options({"bogus": 1})
    with pytest.raises(InputError, match="jpeg-quality"):
        tb.check_run_options(tb.run_options({"jpeg_quality": 0}))


def test_settings_digest_changes_with_any_option() -> None:
    base = tb.run_options()
    d0 = tb.settings_digest(base)
    assert d0 == tb.settings_digest(dict(base))
    assert tb.settings_digest({**base, "estimator": "joint"}) != d0
    assert tb.settings_digest({**base, "max_gap": base["max_gap"] + 1}) != d0


def test_out_dir_holding_other_files_needs_force(tmp_path: Path) -> None:
    (tmp_path / "mine.txt").write_text("keep")
    with pytest.raises(InputError, match="holds no earlier batch; pass --force"):
        tb.check_out_dir(tmp_path, force=False)
    tb.check_out_dir(tmp_path, force=True)
    (tmp_path / "mine.txt").unlink()
    tb.check_out_dir(tmp_path, force=False)  # empty is fine


# --- recordings (rendered once per module) -----------------------------------------------------

@pytest.fixture(scope="module")
def recordings(tmp_path_factory: pytest.TempPathFactory) -> dict:
    """Two small synthetic stereo scenes (known rig), four manifest rows (each scene twice, as
    separate copies) and one row whose videos are missing."""
    from trajsig.calibration.rig_io import save_rig
    from trajsig.calibration.synthetic import make_tm765_rig
    from trajsig.capture.hand_scene import HandScene, SceneConfig
    from trajsig.capture.paths import HandPath

    from trajsig.demo import write_videos

    d = tmp_path_factory.mktemp("recordings")
    rig = make_tm765_rig(seed=3)
    save_rig(rig, d / "rig.yaml")
    for k, shape in enumerate(("loop", "s")):
        sub = d / f"scene{k}"
        sub.mkdir()
        sc = HandScene(rig, SceneConfig(path=HandPath(shape=shape, duration=1.6, n_strokes=1),
                                        n_frames=N_FRAMES, seed=20 + k))
        write_videos(sc, sub, 25.0)
    rows = ["name,left,right,rig,label"]
    for i in range(4):
        sub = d / f"rec{i}"
        shutil.copytree(d / f"scene{i % 2}", sub)
        rows.append(f"rec{i},rec{i}/left.avi,rec{i}/right.avi,rig.yaml,{('loop', 's')[i % 2]}")
    rows.append("nofile,missing/left.avi,missing/right.avi,rig.yaml,none")
    manifest = _write(d / "manifest.csv", "\n".join(rows) + "\n")
    two = _write(d / "two.csv", "\n".join(rows[:3]) + "\n")  # rec0 and rec1: one of each scene
    return {"dir": d, "manifest": manifest, "two": two}


def _rows(out: Path) -> dict[str, dict[str, str]]:
    with (out / "batch.csv").open(encoding="utf-8") as f:
        return {r["name"]: r for r in csv.DictReader(f)}


def _sig_bytes(folder: Path) -> bytes:
    return (folder / "sig.npz").read_bytes()


@pytest.fixture(scope="module")
def two_workers(recordings: dict, tmp_path_factory: pytest.TempPathFactory) -> dict:
    out = tmp_path_factory.mktemp("b2") / "out"
    t0 = time.perf_counter()
    rc = main(["batch", str(recordings["manifest"]), "--out", str(out), "--workers", "2", *RUN_FLAGS])
    return {"out": out, "rc": rc, "seconds": time.perf_counter() - t0}


def test_batch_rows_errors_and_exit_status(two_workers: dict, recordings: dict,
                                           capsys: pytest.CaptureFixture[str]) -> None:
    out = two_workers["out"]
    assert two_workers["rc"] == 1  # one row failed
    rows = _rows(out)
    assert list(rows) == ["rec0", "rec1", "rec2", "rec3", "nofile"]  # manifest order
    for name in ("rec0", "rec1", "rec2", "rec3"):
        r = rows[name]
        assert r["status"] == "ok" and r["error"] == ""
        assert int(r["frames"]) == N_FRAMES and int(r["tracked"]) >= N_FRAMES - 2
        assert 0.9 <= float(r["tracked_fraction"]) <= 1.0
        assert 0 < float(r["reproj_median_px"]) < 1.0 and 0 < float(r["epipolar_median_px"]) < 2.0
        assert 0.1 < float(r["arc_length"]) < 2.0  # metres: a hand path of a few tens of cm
        assert float(r["seconds"]) > 0
    assert rows["rec0"]["label"] == "loop" and rows["rec1"]["label"] == "s"  # carried column
    bad = rows["nofile"]
    assert bad["status"] == "error" and "missing/left.avi: no such file or directory" in bad["error"]
    assert not (out / "nofile").exists()
    doc = json.loads((out / "batch.json").read_text())
    assert doc["totals"]["ok"] == 4 and doc["totals"]["error"] == 1 and doc["totals"]["recordings"] == 5
    assert doc["versions"]["dask"] and doc["versions"]["trajsig"]
    assert doc["settings"]["run_options"]["rerun"] is False
    assert [r["name"] for r in doc["rows"]] == list(rows)
    # the same scene processed twice gives the same signature, bit for bit
    assert _sig_bytes(out / "rec0") == _sig_bytes(out / "rec2")
    assert _sig_bytes(out / "rec1") == _sig_bytes(out / "rec3")
    assert _sig_bytes(out / "rec0") != _sig_bytes(out / "rec1")
    # no staging leftovers
    assert sorted(p.name for p in out.iterdir()) == [".batch", "batch.csv", "batch.json", "rec0", "rec1",
                                                     "rec2", "rec3"]


def test_batch_outputs_equal_trajsig_run(two_workers: dict, recordings: dict, tmp_path: Path) -> None:
    d = recordings["dir"]
    ref = tmp_path / "run"
    assert main(["run", "--left", str(d / "rec1" / "left.avi"), "--right", str(d / "rec1" / "right.avi"),
                 "--rig", str(d / "rig.yaml"), "--out", str(ref), *RUN_FLAGS]) == 0
    got = two_workers["out"] / "rec1"
    assert sorted(p.name for p in got.iterdir()) == sorted(p.name for p in ref.iterdir())
    assert _sig_bytes(got) == _sig_bytes(ref)
    for name in ("traj.csv", "smooth.csv", "rep.csv"):
        assert (got / name).read_bytes() == (ref / name).read_bytes()
    rep_b, rep_r = (json.loads((p / "report.json").read_text()) for p in (got, ref))
    rep_b["tracking"].pop("pairs_per_second")  # a speed, not a result
    rep_r["tracking"].pop("pairs_per_second")
    assert rep_b["tracking"] == rep_r["tracking"] and rep_b["signature"] == rep_r["signature"]
    sig = load_signature(got / "sig.npz")
    assert np.isfinite(sig.kappa).mean() > 0.9


def test_rerun_skips_finished_rows_quickly(two_workers: dict, recordings: dict) -> None:
    out = two_workers["out"]
    before = {n: (out / n / "sig.npz").stat().st_mtime_ns for n in ("rec0", "rec1", "rec2", "rec3")}
    t0 = time.perf_counter()
    rc = main(["batch", str(recordings["manifest"]), "--out", str(out), "--workers", "2", *RUN_FLAGS])
    seconds = time.perf_counter() - t0
    assert rc == 1  # the missing recording is still an error
    rows = _rows(out)
    assert [rows[n]["status"] for n in ("rec0", "rec1", "rec2", "rec3")] == ["skipped"] * 4
    assert int(rows["rec2"]["frames"]) == N_FRAMES  # figures carried over from report.json
    assert rows["nofile"]["status"] == "error"
    assert {n: (out / n / "sig.npz").stat().st_mtime_ns for n in before} == before  # untouched
    assert seconds < two_workers["seconds"] / 4


def test_changed_input_or_settings_redo_only_affected_rows(two_workers: dict, recordings: dict,
                                                          tmp_path: Path) -> None:
    out = tmp_path / "copy"
    shutil.copytree(two_workers["out"], out)
    recs = [r for r in tb.read_manifest(recordings["manifest"]) if r.name != "nofile"]
    # a stale (pending) claim and a staging folder left by a killed run: redone and cleaned
    tb._write_own(out / ".batch" / "rec3.json", '{"state": "pending"}\n')
    (out / ".rec3.abcd1234.partial").mkdir()
    os.utime(Path(recs[1].left), ns=(time.time_ns(), time.time_ns()))  # rec1's left video "changed"
    try:
        summary = tb.run_batch(recs, out, options={"rerun": False},
                               cluster=tb.ClusterOptions(workers=1))
    finally:
        shutil.copystat(recordings["dir"] / "scene1" / "left.avi", recs[1].left)
    status = {r["name"]: r["status"] for r in summary.rows}
    assert status == {"rec0": "skipped", "rec1": "ok", "rec2": "skipped", "rec3": "ok"}
    assert summary.ok
    assert not list(out.glob(".rec3.*"))
    assert _sig_bytes(out / "rec1") == _sig_bytes(two_workers["out"] / "rec1")
    assert _sig_bytes(out / "rec3") == _sig_bytes(two_workers["out"] / "rec3")
    # --force redoes finished rows; other settings too
    opts = tb.run_options({"rerun": False})
    stamp = tb.input_stamp(recs[0], opts)
    digest = tb.settings_digest(opts)
    assert tb.plan_row(out, recs[0], stamp, digest, force=False) == "skip"
    assert tb.plan_row(out, recs[0], stamp, digest, force=True) == "run"
    assert tb.plan_row(out, recs[0], stamp, tb.settings_digest({**opts, "max_gap": 2}), force=False) == "run"
    (out / "rec0" / "rep.csv").unlink()  # incomplete outputs
    assert tb.plan_row(out, recs[0], stamp, digest, force=False) == "run"


def test_retried_task_after_finish_does_not_redo(two_workers: dict, recordings: dict, tmp_path: Path) -> None:
    """What Dask does when a worker dies after the task's work was done: the task runs again."""
    out = tmp_path / "copy"
    shutil.copytree(two_workers["out"], out)
    rec = tb.read_manifest(recordings["manifest"])[0]
    opts = tb.run_options({"rerun": False})
    stamp = tb.input_stamp(rec, opts)
    mtime = (out / "rec0" / "sig.npz").stat().st_mtime_ns
    row = tb.process_recording(rec, opts, str(out), stamp, tb.settings_digest(opts))
    assert row["status"] == "ok" and int(row["frames"]) == N_FRAMES
    assert (out / "rec0" / "sig.npz").stat().st_mtime_ns == mtime  # not redone
    assert not list(out.glob(".rec0*"))  # and no second copy


def test_user_folder_is_not_replaced_without_force(recordings: dict, tmp_path: Path) -> None:
    out = tmp_path / "out"
    (out / ".batch").mkdir(parents=True)
    (out / "rec0").mkdir()
    (out / "rec0" / "notes.txt").write_text("mine")
    rec = tb.read_manifest(recordings["manifest"])[0]
    summary = tb.run_batch([rec], out, options={"rerun": False}, cluster=tb.ClusterOptions(workers=1))
    assert summary.rows[0]["status"] == "error" and "not written by trajsig batch" in summary.rows[0]["error"]
    assert (out / "rec0" / "notes.txt").read_text() == "mine"


def test_one_worker_gives_identical_signatures(two_workers: dict, recordings: dict, tmp_path: Path) -> None:
    out = tmp_path / "b1"
    rc = main(["batch", str(recordings["two"]), "--out", str(out), "--workers", "1", *RUN_FLAGS])
    assert rc == 0
    assert [r["status"] for r in _rows(out).values()] == ["ok", "ok"]
    for n in ("rec0", "rec1"):
        assert _sig_bytes(out / n) == _sig_bytes(two_workers["out"] / n)


# --- a `dask scheduler` + `dask worker` cluster on loopback ------------------------------------

def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def test_scheduler_cluster_gives_identical_signatures(two_workers: dict, recordings: dict,
                                                      tmp_path: Path) -> None:
    port = _free_port()
    addr = f"tcp://127.0.0.1:{port}"
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    procs: list[subprocess.Popen[bytes]] = []
    try:
        procs.append(subprocess.Popen(
            [sys.executable, "-m", "dask", "scheduler", "--host", "127.0.0.1", "--port", str(port),
             "--no-dashboard", "--idle-timeout", "300s"],
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env, cwd=tmp_path))
        procs.append(subprocess.Popen(
            [sys.executable, "-m", "dask", "worker", addr, "--nworkers", "2", "--nthreads", "1",
             "--no-dashboard", "--death-timeout", "60s", "--lifetime", "600s",
             "--local-directory", str(tmp_path / "dask-worker")],
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env, cwd=tmp_path))
        from distributed import Client

        with Client(addr, timeout=60) as c:
            c.wait_for_workers(2, timeout=120)
        out = tmp_path / "bs"
        rc = main(["batch", str(recordings["two"]), "--out", str(out), "--scheduler", addr, *RUN_FLAGS])
        assert rc == 0
        rows = _rows(out)
        assert [rows[n]["status"] for n in ("rec0", "rec1")] == ["ok"] * 2
        for n in ("rec0", "rec1"):
            assert _sig_bytes(out / n) == _sig_bytes(two_workers["out"] / n)
    finally:
        for p in reversed(procs):
            p.terminate()
        for p in reversed(procs):
            try:
                p.wait(timeout=30)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait(timeout=10)


def test_unreachable_scheduler_is_an_error_before_anything_runs(recordings: dict, tmp_path: Path) -> None:
    addr = f"tcp://127.0.0.1:{_free_port()}"
    with pytest.raises(InputError, match=f"--scheduler {addr}: cannot connect"):
        tb.run_batch(recordings["manifest"], tmp_path / "o", options={"rerun": False},
                     cluster=tb.ClusterOptions(scheduler=addr, timeout=2))
    assert not (tmp_path / "o").exists()
    with pytest.raises(InputError, match="tcp://HOST:PORT"):
        tb.ClusterOptions(scheduler="127.0.0.1")
