"""Check that describe() gives the same bits: hash its outputs on a fixed set of inputs.

The "same bits" claims of speed changes (numpy against compiled kernels, old code against new)
are re-runnable with this tool instead of ad-hoc scripts: ``hash`` writes one SHA-1 per case of
every output channel, standard error, start point, first frame and the chosen parameters;
``compare`` lists the cases whose hashes differ between two such files.

Cases: 4 test curves (helix, trefoil, viviani, conical helix; ``signature.curves``) × 9 lengths
(9 … 3000 samples) × 4 Gaussian noise levels (0, 1e-4, 1e-3, 1e-2 × extent; one fixed seed, drawn
in case order), and every 25th recording of the UCI Auslan PowerGlove data (Kadous; the shared
data's ``trajectories/auslan_powerglove``, read as ``trajsig import auslan`` reads it) if present.
A case that raises is recorded by its exception's type and message, so a change of error is a
change too. With ``--jittered`` also :data:`JITTERED` cases on non-uniform times (a noisy helix
and trefoil with ±20 % / ±45 % jittered timestamps: the automatic window from 300 to 2·10⁵
samples, fixed windows 9 and 15, per-order windows whose half-widths differ; the larger ones run
the compiled local fits), then bench_describe_speed's jittered 2·10⁵-sample scaled helix, whose
automatic window puts r‴ on another half-width than the other orders, after the others and
each from their own random draws, so the default cases and their hashes are unchanged.

Run::

    python bench/check_describe_bits.py hash before.json [--mode numpy|compiled|auto] [--jittered]
    python bench/check_describe_bits.py compare before.json after.json

``--mode`` fixes the short-curve kernels (``TRAJSIG_SHORT_KERNEL``); the size-chosen compiled
kernels (τ smoothing, standard-error loops) follow their own rules. ``compare`` exits 1 when any
case differs or is missing, 0 when every case is identical.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
AUSLAN = ROOT.parent / "shared" / "data" / "trajectories" / "auslan_powerglove"
LENGTHS = (9, 15, 30, 50, 100, 200, 400, 1000, 3000)
NOISES = (0.0, 1e-4, 1e-3, 1e-2)
FIELDS = ("kappa", "kappa_s", "tau", "tau_s", "speed", "kappa_se", "kappa_s_se", "tau_se",
          "tau_s_se", "speed_se", "start", "frame")


def signature_hash(sig: object) -> str:
    """SHA-1 of the signature's arrays (:data:`FIELDS`, float64 bytes) and its parameters."""
    m = hashlib.sha1()
    for name in FIELDS:
        a = getattr(sig, name, None)
        if a is not None:
            m.update(name.encode())
            m.update(np.ascontiguousarray(a, dtype=np.float64).tobytes())
    m.update(json.dumps(getattr(sig, "params", {}), sort_keys=True, default=str).encode())
    return m.hexdigest()


def cases() -> Iterator[tuple[str, object]]:
    """(name, Trajectory) of every case, in a fixed order (the noise draws depend on it)."""
    from trajsig.signature import curves
    from trajsig.signature.estimation.noise import extent
    from trajsig.signature.trajectory import Trajectory

    rng = np.random.default_rng(5)
    makers: dict[str, Callable[[int], curves.CurveTruth]] = {
        "helix": lambda n: curves.helix(n=n, turns=1.5, duration=6.0, beta=0.0),
        "trefoil": lambda n: curves.trefoil(n=n),
        "viviani": lambda n: curves.viviani(n=n),
        "conical_helix": lambda n: curves.conical_helix(n=n),
    }
    for cname, make in makers.items():
        for n in LENGTHS:
            c = make(n)
            for noise in NOISES:
                xyz = c.xyz + rng.normal(0.0, noise * extent(c.xyz), c.xyz.shape)
                yield f"{cname}/{n}/{noise:g}", Trajectory(c.t, xyz)
    if AUSLAN.is_dir():
        from trajsig.importers import iter_auslan, read_auslan_sign

        for k, (f, _label, _subject, session) in enumerate(iter_auslan(AUSLAN)):
            if k % 25 == 0:
                yield f"auslan/{session}/{f.name}", read_auslan_sign(f)


JITTERED = (
    # (curve, N, jitter × Δt, describe keywords)
    ("helix", 300, 0.2, {}), ("helix", 2000, 0.2, {}), ("trefoil", 2000, 0.2, {}),
    ("helix", 20_000, 0.2, {}), ("helix", 200_000, 0.2, {}),
    ("helix", 2000, 0.2, {"window": 9, "degree": 6}), ("helix", 20_000, 0.2, {"window": 9, "degree": 6}),
    ("trefoil", 3000, 0.45, {"window": 15, "degree": 6}), ("helix", 200_000, 0.2, {"window": 9, "degree": 6}),
    ("helix", 100_000, 0.2, {"window": [21, 21, 21, 15, 21], "degree": [6, 6, 6, 5, 6]}),
    ("trefoil", 100_000, 0.3, {"window": [15, 21, 25, 19, 25], "degree": [6, 6, 7, 6, 7]}),
)
"""The ``--jittered`` cases: noise 5e-4 × extent, times moved by up to ± jitter × Δt."""


def jittered_cases() -> Iterator[tuple[str, object, dict]]:
    """(name, Trajectory, describe keywords) of every :data:`JITTERED` case, in a fixed order."""
    from trajsig.signature import curves
    from trajsig.signature.estimation.noise import extent
    from trajsig.signature.trajectory import Trajectory

    rng = np.random.default_rng(16)
    for cname, n, jitter, kw in JITTERED:
        c = curves.helix(n=n, turns=1.5 * n / 200, duration=6.0 * n / 200, beta=0.0) if cname == "helix" \
            else curves.trefoil(n=n)
        dt = float(np.median(np.diff(c.t)))
        t = np.sort(c.t + rng.uniform(-jitter, jitter, n) * dt)
        xyz = np.column_stack([np.interp(t, c.t, c.xyz[:, k]) for k in range(3)])
        xyz += rng.normal(0.0, 5e-4 * extent(c.xyz), xyz.shape)
        yield f"jittered/{cname}/{n}/{jitter:g}/{json.dumps(kw, sort_keys=True)}", Trajectory(t, xyz), kw
    # the automatic window on two half-widths (m = 40 for four orders, 38 for r‴: the standard
    # errors' cross-window Gram matrices, local_fit_cross): bench_describe_speed's scaled helix,
    # the positions exact at the jittered times, from its own draws (the cases above unchanged)
    n = 200_000
    rng = np.random.default_rng(1)
    k = n / 200
    c = curves.helix(n=n, turns=1.5 * k, duration=6.0 * k, beta=0.0)
    sigma = 5e-4 * extent(curves.helix(n=200, beta=0.0).xyz)
    t = c.t + rng.uniform(-0.2, 0.2, n) * float(np.median(np.diff(c.t)))
    ph = 2 * np.pi * 1.5 * k * t / (6.0 * k)
    xyz = np.column_stack([2.0 * np.cos(ph), 2.0 * np.sin(ph), 0.5 * ph])
    yield "jittered/scaled_helix/200000/0.2/{}", Trajectory(t, xyz + rng.normal(0.0, sigma, xyz.shape)), {}


def hash_cases(mode: str | None, jittered: bool = False) -> dict[str, str]:
    """{case: hash or ``"error: <type>: <message>"``} for :func:`cases` (and with ``jittered``
    :func:`jittered_cases`) under short-kernel ``mode``."""
    from trajsig.signature.estimation import short_path
    from trajsig.signature.estimation.describe import describe

    if mode is not None:
        short_path.set_mode(mode)
    out: dict[str, str] = {}
    every = [(name, traj, {}) for name, traj in cases()]
    for name, traj, kw in every + (list(jittered_cases()) if jittered else []):
        try:
            out[name] = signature_hash(describe(traj, **kw))
        except Exception as e:  # an error is an outcome to compare
            out[name] = f"error: {type(e).__name__}: {e}"
    return out


def compare(a: dict[str, str], b: dict[str, str]) -> list[str]:
    """Names of the cases that differ or are in one file only, sorted."""
    return sorted(k for k in a.keys() | b.keys() if a.get(k) != b.get(k))


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="cmd", required=True)
    h = sub.add_parser("hash", help="hash every case into a JSON file")
    h.add_argument("out", type=Path)
    h.add_argument("--mode", choices=("auto", "numpy", "compiled"), default=None)
    h.add_argument("--jittered", action="store_true", help="also the jittered-time cases (JITTERED)")
    c = sub.add_parser("compare", help="list the cases whose hashes differ")
    c.add_argument("a", type=Path)
    c.add_argument("b", type=Path)
    args = p.parse_args(argv)
    if args.cmd == "hash":
        out = hash_cases(args.mode, args.jittered)
        tmp = args.out.with_name(args.out.name + ".tmp")
        tmp.write_text(json.dumps(out, indent=0, sort_keys=True) + "\n", encoding="utf-8")
        tmp.replace(args.out)
        errors = sum(v.startswith("error:") for v in out.values())
        print(f"{len(out)} cases ({errors} raised) -> {args.out}")
        return 0
    a = json.loads(args.a.read_text(encoding="utf-8"))
    b = json.loads(args.b.read_text(encoding="utf-8"))
    diff = compare(a, b)
    for k in diff:
        print(f"differs: {k}")
    print(f"{len(a.keys() | b.keys()) - len(diff)} identical, {len(diff)} differ")
    return 1 if diff else 0


if __name__ == "__main__":
    sys.exit(main())
