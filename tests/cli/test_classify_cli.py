"""``trajsig import | learn | generate | classify`` end to end on real MSR Action3D data, and
their one-line errors on bad input."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest
from repo_paths import SHARED_DATA
from scipy.spatial.transform import Rotation
from trajsig.signature.classes import MODEL_FORMAT_VERSION, load_models
from trajsig.signature.signature_io import load_signature
from trajsig.signature.trajectory_io import load_trajectory

from trajsig.cli import main

DATA = SHARED_DATA / "trajectories"
MSR = DATA / "msr_action3d_real3d"
pytestmark = pytest.mark.skipif(not MSR.is_dir(), reason="../shared/data not present")
CLASSES = ("a01", "a07", "a09", "a14")   # high arm wave, draw x, draw circle, forward kick


def one_line_error(capsys, command: str) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert err, "expected an error message"
    last = err[-1]
    assert last.startswith(f"trajsig {command}: error: "), last
    assert "Traceback" not in "\n".join(err)
    return last


def subset(manifest: Path, out: Path, subjects: tuple[str, ...]) -> Path:
    rows = list(csv.DictReader(manifest.open()))
    keep = [r for r in rows if r["label"] in CLASSES and r["subject"] in subjects]
    with out.open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(keep)
    return out


def classify_accuracy(model: Path, test: Path, out: Path, method: str) -> tuple[float, list[dict]]:
    """Run ``classify`` of ``test`` with ``model`` into ``out``: (accuracy, prediction rows)."""
    assert main(["classify", "--model", str(model), "--manifest", str(test), "-o", str(out),
                 "--method", method]) == 0
    rows = list(csv.DictReader(out.open()))
    return float(np.mean([r["label"] == r["predicted"] for r in rows])), rows


@pytest.fixture(scope="module")
def workdir(tmp_path_factory):
    d = tmp_path_factory.mktemp("cls_cli")
    assert main(["import", "msr", str(MSR), "--out", str(d / "msr")]) == 0
    man = d / "msr" / "manifest.csv"
    train = subset(man, d / "msr" / "train.csv", ("s01", "s02", "s03"))
    test = subset(man, d / "msr" / "test.csv", ("s04", "s05", "s06"))
    model = d / "model.npz"
    assert main(["learn", "--manifest", str(train), "-o", str(model), "--window", "11", "--degree", "4",
                 "--components", "1-4"]) == 0
    return d, train, test, model


def test_import_writes_manifest_and_refuses_overwrite(workdir, capsys) -> None:
    d, *_ = workdir
    rows = list(csv.DictReader((d / "msr" / "manifest.csv").open()))
    assert len(rows) == 328 and list(rows[0])[:3] == ["path", "label", "subject"]
    tr = load_trajectory(d / "msr" / rows[0]["path"])
    assert len(tr) == int(rows[0]["frames"])
    capsys.readouterr()
    assert main(["import", "msr", str(MSR), "--out", str(d / "msr")]) == 1
    assert "exists; pass --force" in one_line_error(capsys, "import")


def test_learn_model_contents(workdir) -> None:
    _, train, _, model = workdir
    ms = load_models(model)
    assert set(ms.labels) == set(CLASSES)
    n_train = len(list(csv.DictReader(train.open())))
    assert len(ms.templates) == n_train
    assert dict(ms.describe_options)["window"] == 11
    assert all(1 <= m.n_components <= 4 for m in ms.models.values())


@pytest.mark.parametrize("method", ["dtw", "likelihood"])
def test_classify_writes_predictions_and_accuracy(workdir, capsys, method) -> None:
    d, _, test, model = workdir
    out = d / f"pred_{method}.csv"
    capsys.readouterr()
    acc, rows = classify_accuracy(model, test, out, method)
    msg = capsys.readouterr().out
    assert list(rows[0])[:4] == ["path", "label", "predicted", "score"]
    n_test = len(list(csv.DictReader(test.open())))
    assert len(rows) == n_test
    assert f"accuracy {sum(r['label'] == r['predicted'] for r in rows)}/{n_test}" in msg
    print(f"{method}: accuracy {acc:.3f} on {n_test}")
    # four classes, chance 0.25. Measured 0.31 (dtw) / 0.56 (likelihood) with the default
    # all-channel DTW features after this cycle's estimator changes (0.49 / 0.69 before).
    assert acc >= {"dtw": 0.30, "likelihood": 0.45}[method]
    assert all(r["predicted"] in CLASSES for r in rows)


def test_generate_trajectory_signature_and_samples(workdir) -> None:
    d, _, _, model = workdir
    ms = load_models(model)
    m = ms.model("a09")
    traj_out = d / "circle.csv"
    assert main(["generate", "--model", str(model), "--label", "a09", "-o", str(traj_out), "--sample", "2",
                 "--seed", "3"]) == 0
    tr = load_trajectory(traj_out)
    assert tr.columns["s"][-1] == pytest.approx(m.length_mean, rel=0.02)    # integrated arc length
    assert tr.t[-1] == pytest.approx(m.duration_mean, rel=1e-9)
    for k in (1, 2):
        assert load_trajectory(d / f"circle_sample{k}.csv").n_valid == len(tr)
    sig_out = d / "circle.npz"
    assert main(["generate", "--model", str(model), "--label", "a09", "-o", str(sig_out)]) == 0
    sig = load_signature(sig_out)
    assert sig.speed is not None and len(sig) == m.n_points
    big = d / "circle_big.csv"
    assert main(["generate", "--model", str(model), "--label", "a09", "-o", str(big), "--scale", "2"]) == 0
    assert load_trajectory(big).arc_length() == pytest.approx(2 * tr.arc_length(), rel=1e-6)


def test_generate_pose_follows_the_models_invariance(workdir) -> None:
    """The default model (invariance yaw, up +y): output starts at the origin heading +x
    horizontally, at the reference recording's height angle; --pose recorded starts at the
    reference recording's own start and frame."""
    d, _, _, model = workdir
    m = load_models(model).model("a09")
    assert load_models(model).recognition["features"]["invariance"] == "yaw"
    canon, rec = d / "pose_canon.csv", d / "pose_rec.csv"
    assert main(["generate", "--model", str(model), "--label", "a09", "-o", str(canon)]) == 0
    assert main(["generate", "--model", str(model), "--label", "a09", "-o", str(rec),
                 "--pose", "recorded"]) == 0
    a, b = load_trajectory(canon).xyz, load_trajectory(rec).xyz
    np.testing.assert_allclose(a[0], 0.0, atol=1e-12)
    np.testing.assert_allclose(b[0], m.start, atol=1e-9)
    # the same curve, turned about +y (T's horizontal part to +x, tilt kept) and moved to the origin
    t, up = m.frame[:, 0], np.array([0.0, 1.0, 0.0])
    th = np.arctan2(-t[2], t[0])                        # heading of T about +y (x towards -z)
    r = Rotation.from_rotvec(-th * up).as_matrix()
    rt = r @ t
    assert rt[0] > 0 and rt[2] == pytest.approx(0.0, abs=1e-12) and rt[1] == pytest.approx(t[1])
    np.testing.assert_allclose(a, (b - b[0]) @ r.T, atol=1e-6 * np.ptp(a))


def test_bad_input_one_line_errors(workdir, capsys, tmp_path) -> None:
    _, train, test, model = workdir
    capsys.readouterr()
    # unknown label
    assert main(["generate", "--model", str(model), "--label", "nope", "-o", str(tmp_path / "x.csv")]) == 1
    assert "unknown label 'nope'" in one_line_error(capsys, "generate")
    assert not (tmp_path / "x.csv").exists()
    # manifest pointing at a missing file
    bad = tmp_path / "bad.csv"
    bad.write_text(train.read_text().replace("a01_s01_e01.csv", "missing_file.csv"))
    (tmp_path / "ok.csv").write_text("")
    assert main(["learn", "--manifest", str(bad), "-o", str(tmp_path / "m.npz")]) == 1
    assert "missing file" in one_line_error(capsys, "learn")
    assert not (tmp_path / "m.npz").exists()
    # a class with fewer instances than components
    assert main(["learn", "--manifest", str(train), "-o", str(tmp_path / "m.npz"), "--window", "11",
                 "--components", "20-25"]) == 1
    assert "fewer than the 20 mixture component(s)" in one_line_error(capsys, "learn")
    # a model file from another version
    with np.load(model, allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    arrays["format_version"] = np.array(MODEL_FORMAT_VERSION + 1)
    newer = tmp_path / "newer.npz"
    np.savez(newer, **arrays)
    assert main(["classify", "--model", str(newer), "--manifest", str(test), "-o",
                 str(tmp_path / "p.csv")]) == 1
    assert f"format version {MODEL_FORMAT_VERSION + 1}" in one_line_error(capsys, "classify")
    # not a model at all
    assert main(["generate", "--model", str(test), "--label", "a01", "-o", str(tmp_path / "y.csv")]) == 1
    assert "not a" in one_line_error(capsys, "generate")
    # existing output without --force
    assert main(["learn", "--manifest", str(train), "-o", str(model)]) == 1
    assert "exists; pass --force" in one_line_error(capsys, "learn")


def test_learn_with_tuned_dtw_options(workdir, capsys, tmp_path) -> None:
    """The cross-validated MSR settings (bench/results/signature_tuning.md) reach the CLI: arc-length
    resampling, curvature-only DTW, wavelet smoothing, window 15."""
    _, train, test, _ = workdir
    model = tmp_path / "tuned.npz"
    assert main(["learn", "--manifest", str(train), "-o", str(model), "--window", "15", "--degree", "4",
                 "--smooth", "wavelet", "--arc-resample", "--dtw-weights", "1,0,0,0", "--dtw-bound", "2",
                 "--components", "1-4", "--features", "signature"]) == 0
    ms = load_models(model)
    assert dict(ms.describe_options)["smooth"] == [["wavelet", {}]]
    opts = dict(ms.dtw_options)
    assert opts["arc_resample"] is True
    assert list(opts["scaling"]["weights"]) == [1.0, 0.0, 0.0, 0.0] and opts["scaling"]["bound"] == 2.0
    out = tmp_path / "pred.csv"
    acc, rows = classify_accuracy(model, test, out, "dtw")
    print(f"tuned dtw: accuracy {acc:.3f} on {len(rows)}")
    assert acc > 0.3   # measured 0.34 on these 32 (defaults 0.31; chance 0.25)
    capsys.readouterr()
    assert main(["learn", "--manifest", str(train), "-o", str(tmp_path / "x.npz"),
                 "--dtw-weights", "0,0,0,0"]) == 1
    assert "dtw-weights" in one_line_error(capsys, "learn")


def test_learn_se_weighting(workdir, capsys) -> None:
    """learn --se-weighting stores the flag; classify --method likelihood on the same four MSR
    classes then scores with the standard errors, held to the ordinary model's bound (0.45)."""
    d, train, test, _ = workdir
    model = d / "model_se.npz"
    assert main(["learn", "--manifest", str(train), "-o", str(model), "--window", "11", "--degree", "4",
                 "--components", "1-4", "--se-weighting", "--no-templates"]) == 0
    assert all(m.se_weighting for m in load_models(model).models.values())
    out = d / "pred_se.csv"
    acc, rows = classify_accuracy(model, test, out, "likelihood")
    print(f"se-weighted likelihood: accuracy {acc:.3f} on {len(rows)}")
    assert acc >= 0.45


def test_learn_on_dask_workers_same_model(workdir, capsys, tmp_path) -> None:
    """learn --workers 2 (describing and fitting as Dask tasks) writes the serial model's arrays
    exactly; a trajectory too short to describe is skipped with the same warning, a missing file
    stops it with the same one-line error and no output."""
    _, train, _, _ = workdir
    rows = list(csv.DictReader(train.open()))
    short = tmp_path / "short.csv"
    traj = load_trajectory(train.parent / rows[0]["path"])
    short.write_text("t,x,y,z\n" + "".join(f"{t},{x},{y},{z}\n" for t, (x, y, z) in
                                           zip(traj.t[:3], traj.xyz[:3], strict=True)))
    man = tmp_path / "train.csv"
    with man.open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows([{**r, "path": str((train.parent / r["path"]).resolve())} for r in rows]
                    + [{**rows[0], "path": str(short)}])
    flags = ["--window", "11", "--degree", "4", "--components", "1-4", "--allow-outside-paths"]
    warnings = {}
    for name, extra in (("serial", []), ("dask", ["--workers", "2"])):
        capsys.readouterr()
        out = tmp_path / f"{name}.npz"
        assert main(["learn", "--manifest", str(man), "-o", str(out), *flags, *extra]) == 0
        warnings[name] = [ln for ln in capsys.readouterr().err.splitlines() if "warning: skipped" in ln]
    assert warnings["dask"] == warnings["serial"] and len(warnings["serial"]) == 1
    with np.load(tmp_path / "serial.npz", allow_pickle=False) as a, \
            np.load(tmp_path / "dask.npz", allow_pickle=False) as b:
        assert sorted(a.files) == sorted(b.files)
        for k in a.files:
            assert np.array_equal(a[k], b[k], equal_nan=a[k].dtype.kind == "f"), k
    # the first problem in manifest order decides, wherever the rows were described: a malformed
    # file at the end; with --strict the too-short row before it
    broken = tmp_path / "broken.csv"
    broken.write_text("t,x,y,z\n0,1,2,3\n1,2,abc,4\n")
    bad = tmp_path / "bad.csv"
    with bad.open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows([*csv.DictReader(man.open()), {**rows[0], "path": str(broken)}])
    errors = {}
    for extra in ([], ["--workers", "2"], ["--strict"], ["--strict", "--workers", "2"]):
        assert main(["learn", "--manifest", str(bad), "-o", str(tmp_path / "m.npz"), *flags, *extra]) == 1
        errors[" ".join(extra)] = one_line_error(capsys, "learn")
        assert not (tmp_path / "m.npz").exists()
    assert errors[""] == errors["--workers 2"] and "broken.csv" in errors[""]
    assert errors["--strict"] == errors["--strict --workers 2"] and "short.csv" in errors["--strict"]
    assert main(["learn", "--manifest", str(man), "-o", str(tmp_path / "m.npz"), *flags,
                 "--dashboard", ":8787"]) == 1
    assert "--dashboard needs --workers" in one_line_error(capsys, "learn")
