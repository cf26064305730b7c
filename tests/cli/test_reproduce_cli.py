"""``trajsig reproduce``: the command line of docs/cli.md, its outputs and its one-line errors."""

from __future__ import annotations

import argparse

import numpy as np
import pytest
from trajsig.reproduce.reproduce import reproduce
from trajsig.reproduce.variant import Variant
from trajsig.signature import curves
from trajsig.signature.signature_io import save_signature
from trajsig.signature.trajectory_io import load_trajectory

from trajsig.cli import main
from trajsig.commands.reproduce import add_variant_arguments, variant_from_args


@pytest.fixture(scope="module")
def curve():
    return curves.brief_curve(n=120)


@pytest.fixture()
def files(tmp_path, curve):
    sig = curve.signature()
    save_signature(sig, tmp_path / "sig.npz")
    save_signature(sig, tmp_path / "sig.csv")
    (tmp_path / "gain.csv").write_text("t,gain\n0,1\n3,2\n6,1\n")
    (tmp_path / "short_gain.csv").write_text("t,gain\n0,1\n3,2\n")
    return tmp_path


def _run(capsys, *argv):
    code = main(["reproduce", *map(str, argv)])
    return code, capsys.readouterr().err


def test_npz_gives_back_original(files, curve, capsys):
    out = files / "rep.csv"
    code, err = _run(capsys, files / "sig.npz", "-o", out)
    assert code == 0, err
    rep = load_trajectory(out)
    assert np.array_equal(rep.t, curve.t)
    assert np.abs(rep.xyz - curve.xyz).max() < 1e-3 * curve.length
    assert {"s", "frame_orth_err", "sig_index"} <= set(rep.columns)


def test_all_variant_flags(files, curve, capsys):
    out = files / "v.csv"
    argv = [files / "sig.csv", "-o", out, "--start", "10,20,30", "--frame=-0.119,0.588,0.8,-0.98,-0.199,0",
            "--scale", "1.7", "--speed-profile", files / "gain.csv", "--resample-step", "0.5",
            "--skip-first", "9", "--skip-last", "12", "--reverse", "--integrator", "magnus4"]
    code, err = _run(capsys, *argv)
    assert code == 0, err
    rep = load_trajectory(out)
    ns = argparse.ArgumentParser()
    add_variant_arguments(ns)
    args = ns.parse_args([str(a) for a in argv[3:]])
    expect = reproduce(curve.signature().replace(start=None, frame=None), variant_from_args(args))
    assert len(rep) == 2 * (120 - 21) - 1
    assert np.abs(rep.xyz - expect.xyz).max() < 1e-12
    assert np.allclose(rep.xyz[0], [10, 20, 30])


@pytest.mark.parametrize("integrator", ["euler", "darboux", "magnus4"])
def test_integrator_flag(files, curve, capsys, integrator):
    out = files / f"{integrator}.csv"
    code, _ = _run(capsys, files / "sig.npz", "-o", out, "--integrator", integrator)
    assert code == 0
    rep = load_trajectory(out)
    assert np.abs(rep.xyz - reproduce(curve.signature(), Variant(integrator=integrator)).xyz).max() < 1e-12


def test_speed_gain_equals_scale_cli(files, capsys):
    a, b = files / "a.csv", files / "b.csv"
    assert _run(capsys, files / "sig.npz", "-o", a, "--speed-gain", "3.2")[0] == 0
    assert _run(capsys, files / "sig.npz", "-o", b, "--scale", "3.2")[0] == 0
    assert np.abs(load_trajectory(a).xyz - load_trajectory(b).xyz).max() < 1e-11


@pytest.mark.parametrize(("extra", "message"), [
    (["--frame", "1,0,0,1,0,0"], "parallel"),
    (["--frame", "1,0,0,0.3,0.3,0"], "not orthonormal"),
    (["--scale", "0"], "scale must be a positive"),
    (["--scale", "-2"], "scale must be a positive"),
    (["--resample-step", "0"], "resample step"),
    (["--skip-first", "120"], "smaller than the signature length"),
    (["--skip-last", "500"], "smaller than the signature length"),
    (["--speed-profile", "short_gain.csv"], "covers t = 0..3"),
    (["--speed-profile", "missing.csv"], "no such file"),
    (["--speed-gain", "-1"], "speed gain"),
])
def test_bad_input_one_line_no_output(files, capsys, extra, message):
    out = files / "bad.csv"
    extra = [str(files / e) if e.endswith(".csv") else e for e in extra]
    code, err = _run(capsys, files / "sig.npz", "-o", out, *extra)
    assert code == 1
    assert err.startswith("trajsig reproduce: error: ") and message in err
    assert err.count("\n") == 1
    assert not out.exists()


def test_helix_without_speed_is_an_error(tmp_path, capsys):
    c = curves.helix(n=80, beta=0.0)
    save_signature(c.signature().replace(speed=None), tmp_path / "h.csv")
    code, err = _run(capsys, tmp_path / "h.csv", "-o", tmp_path / "r.csv")
    assert code == 1 and "no usable speed information" in err
    assert not (tmp_path / "r.csv").exists()
    code, err = _run(capsys, tmp_path / "h.csv", "-o", tmp_path / "r.csv", "--length", f"{c.length!r}")
    assert code == 0, err
    rep = load_trajectory(tmp_path / "r.csv")
    assert abs(rep.arc_length() / c.length - 1) < 1e-3


def test_refuses_overwrite(files, capsys):
    out = files / "rep.csv"
    out.write_text("keep")
    code, err = _run(capsys, files / "sig.npz", "-o", out)
    assert code == 1 and "--force" in err
    assert out.read_text() == "keep"
    assert _run(capsys, files / "sig.npz", "-o", out, "--force")[0] == 0
    code, err = _run(capsys, files / "sig.npz", "-o", files / "sig.npz", "--force")
    assert code == 1 and "also an input" in err


def test_npz_output_and_bad_signature(files, capsys):
    code, _ = _run(capsys, files / "sig.npz", "-o", files / "rep.npz")
    assert code == 0
    assert len(load_trajectory(files / "rep.npz")) == 120
    (files / "junk.csv").write_text("a,b\n1,2\n")
    code, err = _run(capsys, files / "junk.csv", "-o", files / "x.csv")
    assert code == 1 and "junk.csv" in err


def test_usage_errors_exit_2(files):
    with pytest.raises(SystemExit) as e:
        main(["reproduce", str(files / "sig.npz"), "-o", str(files / "x.csv"), "--start", "1,2"])
    assert e.value.code == 2
    with pytest.raises(SystemExit) as e:
        main(["reproduce", str(files / "sig.npz"), "-o", str(files / "x.csv"), "--speed-gain", "2",
              "--speed-profile", str(files / "gain.csv")])
    assert e.value.code == 2


def test_negative_values_in_lists(files, curve, capsys):
    """The paper's Fig. 18 start [-50 30 -160] and Fig. 16 frame, written without '='."""
    out = files / "neg.csv"
    code, err = _run(capsys, files / "sig.npz", "-o", out, "--start", "-50,30,-160",
                     "--frame", "-0.119,0.588,0.8,-0.98,-0.199,0", "--scale", "0.58")
    assert code == 0, err
    rep = load_trajectory(out)
    assert np.array_equal(rep.xyz[0], [-50.0, 30.0, -160.0])
    expect = reproduce(curve.signature(), Variant(start=[-50, 30, -160],
                                                  frame=[-0.119, 0.588, 0.8, -0.98, -0.199, 0], scale=0.58))
    assert np.abs(rep.xyz - expect.xyz).max() < 1e-12


def test_describe_then_reproduce_cli(tmp_path, capsys):
    """describe → reproduce on the command line gives back the original (docs/cli.md)."""
    from trajsig.signature.trajectory_io import save_trajectory

    c = curves.viviani(n=120)
    save_trajectory(c.trajectory, tmp_path / "traj.csv")
    assert main(["describe", str(tmp_path / "traj.csv"), "-o", str(tmp_path / "sig.npz")]) == 0
    code, err = _run(capsys, tmp_path / "sig.npz", "-o", tmp_path / "rep.csv")
    assert code == 0, err
    rep = load_trajectory(tmp_path / "rep.csv")
    k = np.searchsorted(c.t, rep.t)
    assert np.allclose(c.t[k], rep.t)
    assert np.abs(rep.xyz - c.xyz[k]).max() < 5e-3 * c.length
