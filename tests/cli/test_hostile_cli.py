"""Hostile inputs run as a user would (issue 17): each ends non-zero with a one-line
``trajsig CMD: error:`` message, no traceback, nothing new left behind and every pre-existing file
byte-identical (tests/hostile_support.py). All in-process (``trajsig.cli.main``), a few ms each."""

from __future__ import annotations

import json
import os
import zipfile
from pathlib import Path

import numpy as np
import pytest
from hostile_support import assert_refused, make_workdir, run_cli, snapshot
from trajsig.signature.trajectory_io import load_trajectory


@pytest.fixture(scope="module")
def ws(tmp_path_factory) -> Path:
    d = make_workdir(tmp_path_factory.mktemp("hostile"))
    (d / "bad").mkdir()  # every test's bad inputs, whichever of them runs first on its worker
    return d


def _write(d: Path, name: str, data: str | bytes) -> Path:
    p = d / "bad" / name
    if isinstance(data, bytes):
        p.write_bytes(data)
    else:
        p.write_text(data, encoding="utf-8")
    return p


def _sig_npz(ws: Path, name: str, **changes) -> Path:
    with np.load(ws / "sig.npz", allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    arrays.update(changes)
    for k in [k for k, v in changes.items() if v is None]:
        del arrays[k]
    p = ws / "bad" / name
    np.savez(p, **arrays)
    return p


HEADER = "t,x,y,z\n"
ROWS = "".join(f"{k / 25},{np.cos(k / 10):.6f},{np.sin(k / 10):.6f},{k / 100}\n" for k in range(60))

# (id, file name, CSV text, expected words in the error)
BAD_TRAJECTORY_CSV = [
    ("underscore-number", "u.csv", HEADER + "0,1_0,0,0\n" + ROWS[ROWS.index("\n") + 1:], "not a number"),
    ("hex-number", "hex.csv", HEADER + "0,0x10,0,0\n" + ROWS[ROWS.index("\n") + 1:], "not a number"),
    ("complex-number", "c.csv", HEADER + "0,2j,0,0\n" + ROWS[ROWS.index("\n") + 1:], "not a number"),
    ("t-1e300", "t300.csv", HEADER + "".join(f"{1e300 * (k + 1)},0,0,{k}\n" for k in range(20)), "t beyond"),
    ("t-overflow-inf", "tinf.csv", HEADER + "0,0,0,0\n1e400,0,0,1\n", "not finite"),
    ("coords-1e308", "c308.csv", HEADER + "".join(f"{k / 25},1e308,{k},0\n" for k in range(20)), "beyond"),
    ("coords-inf", "cinf.csv", HEADER + "0,inf,0,0\n0.04,1,1,1\n", "infinite"),
    ("tiny-t-steps", "tiny.csv", HEADER + "".join(f"{k * 1e-13},{k},0,0\n" for k in range(20)), "too small"),
    ("t-not-increasing", "dec.csv", HEADER + "0,0,0,0\n0,1,1,1\n", "not strictly increasing"),
    ("ragged-row", "rag.csv", HEADER + "0,0,0,0\n1,1,1\n", "fields"),
    ("no-header", "nohead.csv", ROWS, "header lacks"),
    ("empty", "empty.csv", "", "empty"),
    ("header-only", "head.csv", HEADER, "no samples"),
    ("duplicate-column", "dup.csv", "t,x,y,z,x\n0,0,0,0,0\n", "duplicate"),
    ("binary", "bin.csv", b"\x00\xff\xfe" * 100, None),
    ("huge-field-300k", "f300k.csv", HEADER + "0," + "1" * 300_000 + ",0,0\n", None),
    ("latin1", "latin.csv", "t,x,y,z\n0,\xe9,0,0\n".encode("latin-1"), None),
]


@pytest.mark.parametrize(("name", "text", "expect"), [c[1:] for c in BAD_TRAJECTORY_CSV],
                         ids=[c[0] for c in BAD_TRAJECTORY_CSV])
def test_bad_trajectory_csv(ws, capsys, name, text, expect):
    p = _write(ws, name, text)
    assert_refused(capsys, ws, ["describe", p, "-o", ws / "out.npz"], expect)
    assert_refused(capsys, ws, ["smooth", p, "-o", ws / "out.csv", "--method", "moving-average"], expect)


def test_error_never_quotes_file_content(ws, capsys):
    """A CSV (or a manifest row pointing at one) holding a secret: the error names line and column,
    never the content."""
    p = _write(ws, "secret.csv", "s3cr3t:*:20228:0:99999:7:::\nx\n")
    line = assert_refused(capsys, ws, ["describe", p, "-o", ws / "o.npz"])
    assert "s3cr3t" not in line and "20228" not in line
    p = _write(ws, "secret2.csv", HEADER + "0,hunter2,0,0\n")
    line = assert_refused(capsys, ws, ["describe", p, "-o", ws / "o.npz"], "line 2")
    assert "hunter2" not in line


def test_huge_field_beyond_block(ws, capsys):
    """A 17 MB field: bounded, one line (no _csv field-limit traceback)."""
    p = _write(ws, "f17m.csv", HEADER + "0," + "1" * (17 << 20) + ",0,0\n")
    assert_refused(capsys, ws, ["describe", p, "-o", ws / "o.npz"])
    p.unlink()


def test_bom_is_accepted(ws, capsys, tmp_path):
    p = tmp_path / "bom.csv"
    p.write_bytes(b"\xef\xbb\xbf" + (ws / "traj.csv").read_bytes())
    code, _, err = run_cli(capsys, ["describe", p, "-o", tmp_path / "s.npz"])
    assert code == 0, err
    assert np.array_equal(load_trajectory(p).xyz, load_trajectory(ws / "traj.csv").xyz)


BAD_SIGNATURE_CSV = [
    ("kappa-speed-1e308", "k308.csv", "t,kappa,kappa_s,tau,tau_s,speed\n"
     + "".join(f"{k / 25},1e308,0,0,0,1e308\n" for k in range(20)), "beyond"),
    ("tau-inf", "tauinf.csv",
     "t,kappa,kappa_s,tau,tau_s\n" + "".join(f"{k / 25},1,0,inf,0\n" for k in range(20)),
     "infinite"),
    ("complex-kappa", "kc.csv", "t,kappa,kappa_s,tau,tau_s\n0,1+2j,0,0,0\n", "not a number"),
]


@pytest.mark.parametrize(("name", "text", "expect"), [c[1:] for c in BAD_SIGNATURE_CSV],
                         ids=[c[0] for c in BAD_SIGNATURE_CSV])
def test_bad_signature_csv(ws, capsys, name, text, expect):
    p = _write(ws, name, text)
    assert_refused(capsys, ws, ["reproduce", p, "-o", ws / "rep.csv"], expect)


def _npy_header_only(shape: tuple[int, ...]) -> bytes:
    import io

    buf = io.BytesIO()
    np.lib.format.write_array_header_1_0(buf, {"descr": "<f8", "fortran_order": False, "shape": shape})
    return buf.getvalue() + bytes(64)


def test_bad_signature_npz(ws, capsys, tmp_path):
    cases = {
        "format_version-array": (_sig_npz(ws, "fv.npz", format_version=np.array([1, 2])), "format_version"),
        "lost_start-array": (_sig_npz(ws, "ls.npz", lost_start=np.arange(3)), "lost_start"),
        "lost_start-negative": (_sig_npz(ws, "lsn.npz", lost_start=np.array(-4)), "lost_start"),
        "params_json-list": (_sig_npz(ws, "pj.npz", params_json=np.array("[1, 2]")), "JSON object"),
        "params_json-deep": (_sig_npz(ws, "pjd.npz", params_json=np.array("[" * 100_000 + "]" * 100_000)),
                             "params_json"),
        "complex-kappa": (_sig_npz(ws, "kc.npz", kappa=np.load(ws / "sig.npz")["kappa"] + 1j), "'kappa'"),
        "kappa-2d": (_sig_npz(ws, "k2.npz", kappa=np.zeros((3, 3))), "'kappa'"),
        "kappa-short": (_sig_npz(ws, "ks.npz", kappa=np.zeros(3)), "'kappa'"),
        "tau-inf": (_sig_npz(ws, "ti.npz", tau=np.full(80, np.inf)), "infinite"),
        "missing-channel": (_sig_npz(ws, "mc.npz", tau_s=None), "missing tau_s"),
        "object-array": (None, "Python objects"),
        "declares-1e12-samples": (None, "truncated or corrupt"),
    }
    obj = ws / "bad" / "obj.npz"
    with zipfile.ZipFile(obj, "w") as zf:
        for k in ("t", "kappa", "kappa_s", "tau", "tau_s"):
            import io

            buf = io.BytesIO()
            np.lib.format.write_array(buf, np.array([1, "a"], dtype=object), allow_pickle=True)
            zf.writestr(f"{k}.npy", buf.getvalue())
    cases["object-array"] = (obj, "Python objects")
    big = ws / "bad" / "big.npz"
    with zipfile.ZipFile(big, "w") as zf:
        for k in ("t", "kappa", "kappa_s", "tau", "tau_s"):
            zf.writestr(f"{k}.npy", _npy_header_only((10**12,)))
    cases["declares-1e12-samples"] = (big, "truncated or corrupt")
    for name, (p, expect) in cases.items():
        line = assert_refused(capsys, ws, ["reproduce", p, "-o", ws / "rep.csv"], expect)
        assert "allow_pickle" not in line, name


def test_not_an_npz(ws, capsys):
    text = _write(ws, "text.npz", "t,x,y,z\n0,0,0,0\n")
    line = assert_refused(capsys, ws, ["reproduce", text, "-o", ws / "r.csv"], "not an NPZ file")
    assert "pickle" not in line
    npy = ws / "bad" / "arr.npy"
    np.save(npy, np.zeros(4))
    renamed = ws / "bad" / "arr_renamed.npz"
    os.replace(npy, renamed)
    assert_refused(capsys, ws, ["reproduce", renamed, "-o", ws / "r.csv"], ".npy array, not an NPZ")
    assert_refused(capsys, ws, ["describe", text, "-o", ws / "o.csv"], "not an NPZ file")


def test_non_regular_inputs(ws, capsys):
    fifo = ws / "bad" / "fifo.csv"
    fifo.parent.mkdir(exist_ok=True)
    if not fifo.exists():
        os.mkfifo(fifo)
    assert_refused(capsys, ws, ["describe", fifo, "-o", ws / "o.npz"], "FIFO")  # would hang
    assert_refused(capsys, ws, ["describe", "/dev/zero", "-o", ws / "o.npz"], "device")
    assert_refused(capsys, ws, ["describe", ws / "data", "-o", ws / "o.npz"], "folder")
    assert_refused(capsys, ws, ["track", "--left", fifo, "--right", ws / "right.avi", "--rig",
                                ws / "rig.json",
                                "-o", ws / "o.csv"], "FIFO")
    assert_refused(capsys, ws, ["track", "--left", ws / "nope.avi", "--right", ws / "right.avi", "--rig",
                                ws / "rig.json", "-o", ws / "o.csv"], "no such")


def test_outputs_never_replace_non_regular_files(ws, capsys):
    """-o onto a FIFO, a device, a symlink (to /proc/self/fd/1): refused even with --force, and
    the message does not suggest --force."""
    fifo = ws / "bad" / "out_fifo.csv"
    fifo.parent.mkdir(exist_ok=True)
    if not fifo.exists():
        os.mkfifo(fifo)
    link = ws / "bad" / "stdout.csv"
    if not os.path.lexists(link):
        os.symlink("/proc/self/fd/1", link)
    for out in (fifo, link):
        for force in ([], ["--force"]):
            line = assert_refused(capsys, ws, ["smooth", ws / "traj.csv", "-o", out, "--method",
                                               "moving-average", *force], "not a regular file")
            assert "--force" not in line
    assert_refused(capsys, ws, ["describe", ws / "traj.csv", "-o", link, "--force"], "symbolic link")
    assert os.path.islink(link) and os.readlink(link) == "/proc/self/fd/1"


def test_output_rules(ws, capsys):
    assert_refused(capsys, ws, ["describe", ws / "traj.csv", "-o", ws / "sig.npz"], "exists; pass --force")
    assert_refused(capsys, ws, ["smooth", ws / "traj.csv", "-o", ws / "traj.csv", "--force", "--method",
                                "moving-average"], "also an input")
    hard = ws / "bad" / "hardlink.csv"
    if not hard.exists():
        os.link(ws / "traj.csv", hard)
    assert_refused(capsys, ws, ["smooth", ws / "traj.csv", "-o", hard, "--force", "--method",
                                "moving-average"],
                   "also an input")
    assert_refused(capsys, ws, ["smooth", ws / "traj.csv", "-o", f"{ws}/outdir/", "--method",
                                "moving-average"],
                   "names a folder")
    assert_refused(capsys, ws, ["smooth", ws / "traj.csv", "-o", ws / "data", "--force", "--method",
                                "moving-average"], "directory")


def test_run_recording_is_never_an_input(ws, capsys):
    for target in ("left.avi", "rig.json"):
        assert_refused(capsys, ws, ["run", "--left", ws / "left.avi", "--right", ws / "right.avi", "--rig",
                                    ws / "rig.json", "--out", ws / "runout", "--rrd", ws / target, "--force"],
                       "also an input")


def test_same_source_twice(ws, capsys):
    assert_refused(capsys, ws, ["track", "--left", ws / "left.avi", "--right", ws / "left.avi", "--rig",
                                ws / "rig.json", "-o", ws / "o.csv"], "same source")
    assert_refused(capsys, ws, ["run", "--left", ws / "left.avi", "--right", ws / "left.avi", "--rig",
                                ws / "rig.json", "--out", ws / "o"], "same source")
    assert_refused(capsys, ws, ["calibrate", "--left", ws / "L", "--right", ws / "L", "-o", ws / "rig2.yaml",
                                "--board", "9x6"],
                   "same source")


def test_calibrate_outputs_collide(ws, capsys):
    """-o x_left.yaml with --camera-info x: two outputs of one command are one file."""
    assert_refused(capsys, ws, ["calibrate", "--left", ws / "L", "--right", ws / "R", "-o",
                                ws / "x_left.yaml", "--camera-info", ws / "x", "--board", "9x6"], "same file")


def test_track_debug_video_type(ws, capsys):
    assert_refused(capsys, ws, ["track", "--left", ws / "left.avi", "--right", ws / "right.avi", "--rig",
                                ws / "rig.json", "-o", ws / "o.csv", "--debug-video", ws / "dbg.txt"],
                   ".mp4 or .avi")


BAD_OPTIONS = [
    ("noise-1e308", ["describe", "{ws}/traj.csv", "-o", "{ws}/o.npz", "--noise", "1e308"], "--noise"),
    ("scale-1e308", ["reproduce", "{ws}/sig.npz", "-o", "{ws}/o.csv", "--scale", "1e308"], "--scale"),
    ("length-inf", ["reproduce", "{ws}/sig.npz", "-o", "{ws}/o.csv", "--length", "inf"], "--length"),
    ("scale-underscore", ["reproduce", "{ws}/sig.npz", "-o", "{ws}/o.csv", "--scale", "1_0"], "--scale"),
    ("roi-nan", ["track", "--left", "{ws}/left.avi", "--right", "{ws}/right.avi", "--rig", "{ws}/rig.json",
                 "-o", "{ws}/o.csv", "--roi-left", "nan,0,10,10", "--roi-right", "0,0,10,10"], "--roi-left"),
    ("min-confidence-5", ["track", "--left", "{ws}/left.avi", "--right", "{ws}/right.avi", "--rig",
                          "{ws}/rig.json", "-o", "{ws}/o.csv", "--min-confidence", "5"], "--min-confidence"),
    ("seed-negative", ["learn", "--manifest", "{ws}/data/manifest.csv", "-o", "{ws}/m.npz", "--seed", "-1"],
     "--seed"),
    ("span-100001", ["smooth", "{ws}/traj.csv", "-o", "{ws}/o.csv", "--method", "moving-average", "--span",
                     "100001"], "--span"),
    ("resample-step-1e-7", ["reproduce", "{ws}/sig.npz", "-o", "{ws}/o.csv", "--resample-step", "1e-7"],
     "TRAJSIG_MAX_SAMPLES"),
    ("max-frames-underscore", ["run", "--left", "{ws}/left.avi", "--right", "{ws}/right.avi", "--rig",
                               "{ws}/rig.json", "--out", "{ws}/o", "--max-frames", "1_0"], "--max-frames"),
]


@pytest.mark.parametrize(("argv", "expect"), [c[1:] for c in BAD_OPTIONS], ids=[c[0] for c in BAD_OPTIONS])
def test_bad_options(ws, capsys, argv, expect):
    assert_refused(capsys, ws, [a.format(ws=ws) for a in argv], expect)


BAD_RIGS = {
    "image_width-Infinity": ('{"image_width": Infinity}', "Infinity"),
    "deep-nesting": ("[" * 100_000 + "]" * 100_000, "nested too deeply"),
    "image_width-768.9": (None, "whole number"),
    "singular-M1": (None, "M1 is singular"),
    "nan-D1": (None, "D1 has NaN"),
    "M1-text": (None, "M1 is not a numeric matrix"),
    "T-wrong-size": (None, "T must be"),
    "not-an-object": ("[1, 2, 3]", "must be an object"),
}


@pytest.mark.parametrize("case", sorted(BAD_RIGS))
def test_bad_rig_files(ws, capsys, case):
    from hostile_support import RIG

    text, expect = BAD_RIGS[case]
    if text is None:
        rig = json.loads(json.dumps(RIG))
        if case == "image_width-768.9":
            rig["image_width"] = 768.9
        elif case == "singular-M1":
            rig["M1"] = [[800.0, 800.0, 320], [800.0, 800.0, 240], [0, 0, 1]]
        elif case == "nan-D1":
            rig["D1"] = [[float("nan"), 0, 0, 0, 0]]
        elif case == "M1-text":
            rig["M1"] = "eye"
        elif case == "T-wrong-size":
            rig["T"] = [1.0, 2.0]
        text = json.dumps(rig)  # NaN written as NaN: refused like Infinity when it is the case
        if case == "nan-D1":
            expect = "NaN"
    p = _write(ws, f"rig_{case}.json", text)
    assert_refused(capsys, ws, ["track", "--left", ws / "left.avi", "--right", ws / "right.avi", "--rig", p,
                                "-o", ws / "o.csv"], expect)


def test_view_bad_recordings(ws, capsys):
    junk = _write(ws, "junk.rrd", b"RRF2" + b"\x00" * 40)
    assert_refused(capsys, ws, ["view", junk, "--summary"])
    text = _write(ws, "text.rrd", "hello")
    assert_refused(capsys, ws, ["view", text, "--summary"], "not a Rerun recording")


def test_view_web_port_in_use_is_refused_before_announcing(ws, capsys):
    """A port something listens on: one line naming the port, and no 'serving ... at' line first."""
    import socket

    rrd = _write(ws, "web.rrd", b"RRF2" + b"\x00" * 40)
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        last = assert_refused(capsys, ws, ["view", rrd, "--web", "--web-port", port],
                              f"port {port} on 127.0.0.1 is in use")
    assert "serving" not in last
    assert_refused(capsys, ws, ["view", rrd, "--web", "--web-port", "70000"], "TCP port 0..65535")


def test_view_web_port_zero_announces_the_real_port(ws, capsys, monkeypatch):
    """--web-port 0: a free port is chosen up front; the announcement and the viewer get that port."""
    from trajsig.commands import view

    rrd = _write(ws, "web0.rrd", b"RRF2" + b"\x00" * 40)
    seen: list[list[str]] = []
    monkeypatch.setattr(view, "run_viewer", lambda cmd: seen.append(cmd) or 0)
    code, _out, err = run_cli(capsys, ["view", rrd, "--web", "--web-port", "0"])
    assert code == 0 and len(seen) == 1
    port = int(seen[0][seen[0].index("--web-viewer-port") + 1])
    assert 0 < port < 65536 and f"http://127.0.0.1:{port} " in err and ":0 " not in err


def test_import_refuses_non_empty_out(ws, capsys):
    src = ws / "bad" / "msr_src"
    src.mkdir(parents=True, exist_ok=True)
    assert_refused(capsys, ws, ["import", "msr", src, "--out", ws / "data"], "exists; pass --force")


def test_manifest_paths_stay_inside(ws, capsys, tmp_path):
    """A manifest naming ../../etc/passwd (or an absolute path) is refused unless
    --allow-outside-paths; the target's content is never printed."""
    d = ws / "bad" / "man"
    d.mkdir(parents=True, exist_ok=True)
    man = d / "m.csv"
    man.write_text("path,label\n../../../../../../etc/passwd,a\n/etc/passwd,b\n", encoding="utf-8")
    line = assert_refused(capsys, ws, ["learn", "--manifest", man, "-o", ws / "m.npz"],
                          "--allow-outside-paths")
    assert "root:" not in line
    # allowed: the file is read but its content still never reaches the message
    before = snapshot(ws)
    code, _, err = run_cli(capsys, ["learn", "--manifest", man, "-o", tmp_path / "m.npz",
                                      "--allow-outside-paths", "--strict"])
    assert code == 1 and "root:" not in err and "Traceback" not in err and snapshot(ws) == before


@pytest.fixture(scope="module")
def model(ws, tmp_path_factory) -> Path:
    m = tmp_path_factory.mktemp("model") / "model.npz"
    from hostile_support import main

    assert main(["learn", "--manifest", str(ws / "data" / "manifest.csv"), "-o", str(m), "--components",
                 "1-1", "--window", "11", "--degree", "4"]) == 0
    return m


def test_classify_output_is_never_a_manifest_row(ws, capsys, model):
    assert_refused(capsys, ws, ["classify", "--model", model, "--manifest", ws / "data" / "manifest.csv",
                                "-o", ws / "data" / "h0.csv", "--force"], "also an input")


def test_tampered_models(ws, capsys, model):
    with np.load(model, allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    cases = {
        "meta_json-list": ({"meta_json": np.array("[1]")}, "meta_json"),
        "model-json-list": ({"m0_json": np.array("[1, 2]")}, "m0_json"),
        "means-1d": ({"m0_means": np.zeros(4)}, "m0_means"),
        "weights-mismatch": ({"m0_weights": np.ones(7)}, "disagree"),
        "labels-numbers": ({"labels": np.arange(2.0)}, "labels"),
        "covariances-nan": ({"m0_covariances": np.full_like(arrays["m0_covariances"], np.nan)}, "NaN"),
        "offsets-out-of-range": ({"tmpl_offsets": arrays["tmpl_offsets"] * 1000}, "offsets"),
    }
    for name, (changes, expect) in cases.items():
        p = ws / "bad" / f"model_{name}.npz"
        np.savez(p, **{**arrays, **changes})
        assert_refused(capsys, ws, ["classify", "--model", p, "--manifest", ws / "data" / "manifest.csv",
                                    "-o", ws / "pred.csv"], expect)
        assert_refused(capsys, ws, ["generate", "--model", p, "--label", "a", "-o", ws / "g.npz"], expect)


def test_n_points_refused_before_allocating(ws, capsys, model):
    assert_refused(capsys, ws, ["generate", "--model", model, "--label", "a", "-o", ws / "g.csv",
                                "--n-points", "100000000"], "TRAJSIG_MAX_SAMPLES")
    assert_refused(capsys, ws, ["learn", "--manifest", ws / "data" / "manifest.csv", "-o", ws / "m2.npz",
                                "--n-points", "100000000"], "TRAJSIG_MAX_SAMPLES")


def test_labels_escaped_and_spreadsheet_safe(ws, capsys, model, tmp_path):
    """A label with a terminal escape is printed escaped; labels that look like formulas are
    neutralised in predictions.csv (a leading ')."""
    import csv
    import shutil

    d = tmp_path / "lab"
    d.mkdir()
    for i in range(2):
        shutil.copy(ws / "data" / f"h{i}.csv", d / f"h{i}.csv")
    (d / "m.csv").write_text("path,label\nh0.csv,=HYPERLINK(\"x\")\nh1.csv,\x1b[31mred\n", encoding="utf-8")
    code, out, err = run_cli(capsys, ["classify", "--model", model, "--manifest", d / "m.csv", "-o",
                                      d / "p.csv"])
    assert code == 0, err
    assert "\x1b" not in out and "\x1b" not in err
    rows = list(csv.DictReader((d / "p.csv").open(encoding="utf-8")))
    assert rows[0]["label"] == "'=HYPERLINK(\"x\")"
    assert oct(os.stat(d / "p.csv").st_mode & 0o777) == oct(0o666 & ~_umask())


def _umask() -> int:
    m = os.umask(0o022)
    os.umask(m)
    return m


def test_rerun_writer_failure_is_one_line():
    """``run`` on a full disk: the Rerun SDK raises RuntimeError("File-writer thread shut down
    prematurely") on flush; the command reports it as a one-line error; other errors pass."""
    from trajsig.cli_common import CommandError, recording_errors_as_input_errors

    with pytest.raises(CommandError, match="cannot write the Rerun recording"), \
            recording_errors_as_input_errors():
        raise RuntimeError("File-writer thread shut down prematurely")
    with pytest.raises(RuntimeError, match="unrelated"), recording_errors_as_input_errors():
        raise RuntimeError("unrelated")


# --- commands added since the catalogue was written: rig, batch, learn --features/--invariance ---

RIG_ARGS = ["--M1=800,0,320,0,800,240,0,0,1", "--D1=0,0,0,0,0", "--M2=800,0,320,0,800,240,0,0,1",
            "--D2=0,0,0,0,0", "--R=0,0,0", "--T=-0.1,0,0", "--size", "640x480"]


@pytest.mark.parametrize(("extra", "expect"), [
    (["-o", "{ws}/rig.json"], "exists; pass --force"),
    (["-o", "{ws}/rig.json", "--force", "--params", "{ws}/rig.json"], "is also an input"),
    (["-o", "{ws}/new.yaml", "--force", "--left-camera", "{ws}/new.yaml"], None),
    (["-o", "{ws}/r.txt"], "must end in .yaml, .yml or .json"),
    (["-o", "{ws}/L/"], "names a folder"),
    (["-o", "/dev/null", "--force"], "not a regular file"),
    (["-o", "{ws}/r.yaml", "--T=1e309,0,0"], "NaN or infinite"),
    (["-o", "{ws}/r.yaml", "--size", "640x480.5"], "expected WIDTHxHEIGHT"),
    (["-o", "{ws}/r.yaml", "--size", "0x0"], "must be positive"),
    (["-o", "{ws}/r.yaml", "--square", "nan"], "positive finite number"),
    (["-o", "{ws}/r.yaml", "--R=0,0,0,1"], "Rodrigues vector"),
    (["-o", "{ws}/r.yaml", "--params", "{ws}/left.avi"], None),
    (["-o", "{ws}/r.yaml", "--left-camera", "{ws}/rig.json", "--right-camera", "{ws}/rig.json"],
     "no camera matrix"),
])
def test_rig_hostile(ws, capsys, extra, expect):
    argv = ["rig", *RIG_ARGS, *[a.format(ws=ws) for a in extra]]
    assert_refused(capsys, ws, argv, expect)


def test_rig_params_fifo_is_named_as_a_fifo(ws, capsys, tmp_path):
    fifo = tmp_path / "p.fifo"
    os.mkfifo(fifo)
    assert_refused(capsys, ws, ["rig", *RIG_ARGS, "-o", ws / "r.yaml", "--params", fifo], "FIFO")


def test_rig_params_text_with_bom_is_accepted(ws, capsys, tmp_path):
    p = tmp_path / "r.txt"
    p.write_text("\ufeffR = [1 0 0; 0 1 0; 0 0 1]\n", encoding="utf-8")
    code, _out, err = run_cli(capsys, ["rig", *RIG_ARGS, "-o", tmp_path / "ok.yaml", "--params", p])
    assert code == 0, err


def test_batch_hostile(ws, capsys):
    m = _write(ws, "b.csv", "name,left,right,rig\nx,left.avi,right.avi,rig.json\n")
    assert_refused(capsys, ws, ["batch", m, "--out", m], "is not a directory")
    assert_refused(capsys, ws, ["batch", m, "--out", ws / "data"], "not empty and holds no earlier batch")
    assert_refused(capsys, ws, ["batch", m, "--out", ws / "bo", "--workers", "0"], "positive integer")
    for name in ("../up", "a/b", ".", "batch.json"):
        bad = _write(ws, "bad_batch.csv", f"name,left,right,rig\n{name},left.avi,right.avi,rig.json\n")
        assert_refused(capsys, ws, ["batch", bad, "--out", ws / "bo"], "not a safe folder name")


@pytest.mark.parametrize(("extra", "expect"), [
    (["--features", "bogus"], "invalid choice"),
    (["--invariance", "bogus"], "invalid choice"),
    (["--up", "0,0,0"], "not all 0"),
    (["--up", "nan,1,0"], "three finite numbers"),
    (["--up", "1,0"], "three finite numbers"),
    (["--n-points", "100000000"], "exceed the limit"),
    (["--n-points", "1"], "--n-points: expected a ≥ 2 integer"),
])
def test_learn_feature_options_hostile(ws, capsys, extra, expect):
    assert_refused(capsys, ws, ["learn", "--manifest", ws / "data" / "manifest.csv", "-o", ws / "m.npz",
                                *extra], expect)


def test_up_direction_of_huge_numbers_is_their_direction():
    from trajsig.signature.matching.motion_features import parse_up
    np.testing.assert_allclose(parse_up("1e308,1e308,0"), [2 ** -0.5, 2 ** -0.5, 0.0], rtol=1e-15)
    np.testing.assert_allclose(parse_up("0,-5e-320,0"), [0.0, -1.0, 0.0])
