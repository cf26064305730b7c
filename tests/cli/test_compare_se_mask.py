"""``trajsig compare --se-mask``: uncertain values left out of the signature DTW."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from trajsig.signature import curves
from trajsig.signature.estimation.describe import describe
from trajsig.signature.estimation.noise import extent
from trajsig.signature.signature_io import save_signature
from trajsig.signature.trajectory import Trajectory

from trajsig.cli import main


def test_cli_compare_se_mask(tmp_path: Path, capsys) -> None:
    """Two noisy copies (5e-4 × extent) of one pure minimum-jerk curve: the κ spikes next to the
    stops dominate the default distance; with ``--se-mask 0.5`` it falls by more than 10×; a
    non-positive R is a one-line error."""
    c = curves.frenet_serret_curve(
        lambda s: (0.9 + 0.4 * np.sin(0.6 * s), 0.24 * np.cos(0.6 * s)),
        lambda s: (0.25 * np.sin(0.9 * s), 0.225 * np.cos(0.9 * s)), 11.0, n=99, duration=3.0, beta=1.0)
    rng = np.random.default_rng(2)
    paths = []
    for k in range(2):
        p = tmp_path / f"s{k}.csv"
        x = c.xyz + rng.normal(0.0, 5e-4 * extent(c.xyz), c.xyz.shape)
        save_signature(describe(Trajectory(c.t, x)), p)
        paths.append(str(p))
    dist = {}
    for extra in ([], ["--se-mask", "0.5"]):
        capsys.readouterr()
        assert main(["compare", *paths, "--json", *extra]) == 0
        dist[bool(extra)] = json.loads(capsys.readouterr().out)["normalized"]
    assert dist[True] < 0.1 * dist[False]
    capsys.readouterr()
    try:
        code = main(["compare", *paths, "--se-mask", "0"])
    except SystemExit as e:
        code = int(e.code or 0)
    err = capsys.readouterr().err.strip().splitlines()
    assert code != 0 and len(err) == 1 and err[0].startswith("trajsig compare: error:")
