"""Lazily compiled kernels (:mod:`trajsig.signature.lazy_jit`): importing trajsig.reproduce and a
demo-sized fitted-pose describe import no numba; every kernel gives the same bits run as Python
and compiled; the size threshold routes the calls."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from trajsig.reproduce import channels, frames, integrators, speed
from trajsig.signature.lazy_jit import NEVER, lazy_jit

SCRIPT = """
import sys
import numpy as np
import trajsig.reproduce
import trajsig.signature.matching
from trajsig.reproduce.describe import describe_posed
from trajsig.signature import curves
from trajsig.signature.estimation.options import DescribeOptions
from trajsig.signature.trajectory import Trajectory
c = curves.brief_curve(n=150)
x = 0.2 * c.xyz / np.ptp(c.xyz, axis=0).max() + np.random.default_rng(0).normal(0, 1e-3, c.xyz.shape)
traj = Trajectory(np.arange(150) / 25.0, x)
sig, = describe_posed(traj, DescribeOptions(pose="fitted"))
frenet, = describe_posed(traj, DescribeOptions(pose="frenet"))
assert np.allclose(sig.frame.T @ sig.frame, np.eye(3)) and not np.allclose(sig.frame, frenet.frame)
print(len(sig), sorted(m for m in sys.modules if m == "numba" or m.startswith("numba.") or m == "llvmlite"))
"""


def test_reproduce_and_posed_describe_import_no_numba() -> None:
    out = subprocess.run([sys.executable, "-c", SCRIPT], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "150 []", out.stdout + out.stderr


def _unit_quats(rng: np.random.Generator, n: int) -> np.ndarray:
    q = rng.normal(size=(n, 4))
    return q / np.linalg.norm(q, axis=1)[:, None]


def _cases(n: int) -> dict[str, tuple]:
    """Inputs of every reproduce kernel, n samples, with the branches the kernels have: NaN
    slopes (linear pieces), tiny and large helix angles, non-uniform and uniform times."""
    rng = np.random.default_rng(n)
    t = np.cumsum(rng.uniform(0.5, 1.5, n))
    tu = np.arange(n) * 0.04
    y = np.sin(t)
    first = np.clip(np.arange(n) - 2, 0, n - 5)
    idx = first[:, None] + np.arange(5)[None, :]
    k = rng.uniform(0.0, 30.0, n)
    k[::7] = 1e-9
    ta = rng.uniform(-10.0, 10.0, n)
    ks = rng.normal(size=n)
    ks[::5] = np.nan
    h = rng.uniform(0.001, 0.05, n - 1)
    fr = frames._cumulative_frames.py_func(np.array([1.0, 0, 0, 0]), _unit_quats(rng, n - 1))
    fr[3, 1, 2] = np.nan
    cs = np.cos(t)
    cs[::4] *= 50.0
    cs[1] = np.nan
    q0, e3 = np.array([0.5, 0.5, 0.5, 0.5]), np.eye(3)
    return {
        "implausible": (channels._implausible, (y, cs, t, 0.5, 0.3)),
        "implausible_no_fd": (channels._implausible, (y, cs, t, 0.5, -1.0)),
        "cumulative_frames": (frames._cumulative_frames, (q0, _unit_quats(rng, n))),
        "orthonormality_error": (frames._orthonormality_error, (fr + rng.normal(0, 1e-9, fr.shape),)),
        "darboux_2": (integrators._darboux_loop, (k, ks, ta, ks[::-1].copy(), h, rng.uniform(0.9, 1.1, n - 1),
                                                  np.array([1.0, 0, 0, 0]), np.zeros(3), 2)),
        "darboux_1": (integrators._darboux_loop, (k, ks, ta, ks, h, np.ones(n - 1), np.array([0.0, 1, 0, 0]),
                                                  np.ones(3), 1)),
        "euler": (integrators._euler_loop, (k * 0.1, ta * 0.1, *[np.r_[h, 0.0]] * 2, np.zeros(3), e3)),
        "lagrange_weights": (speed._lagrange_weights, (t, idx)),
        "fd_derivative": (speed.fd_derivative, (t, y, 5)),
        "fd_derivative_uniform": (speed.fd_derivative, (tu, y, 5)),
        "fd_derivative_w3": (speed.fd_derivative, (t, y, 3)),
        "hermite_steps": (speed._hermite_steps, (t, y - 0.5, np.where(ks > 0, np.nan, np.cos(t) * 9))),
    }


def _as_tuple(r: object) -> tuple:
    return r if isinstance(r, tuple) else (r,)


@pytest.mark.parametrize("name", sorted(_cases(8)))
def test_python_and_compiled_paths_are_bit_identical(name: str) -> None:
    for n in (8, 400):
        kernel, args = _cases(n)[name]
        py = _as_tuple(kernel.py_func(*args))
        jit = _as_tuple(kernel.compiled()(*args))
        assert len(py) == len(jit)
        for a, b in zip(py, jit, strict=True):
            assert a.dtype == b.dtype and a.shape == b.shape
            assert np.array_equal(a, b, equal_nan=True), (name, n, np.nanmax(np.abs(a - b)))
        assert all(np.isfinite(a).any() for a in py)  # not an all-NaN comparison


@lazy_jit()
def _twice(x: float) -> float:
    return 2.0 * x


@lazy_jit(min_size=100)
def _total_twice(a: np.ndarray) -> float:
    s = 0.0
    for i in range(a.shape[0]):
        s += _twice(a[i])
    return s


def test_threshold_routes_calls_and_compiled_callees() -> None:
    small, large = np.arange(99.0), np.arange(100.0)
    assert _twice.min_size == NEVER
    assert _total_twice(small) == 2.0 * small.sum()
    assert not _total_twice.is_compiled and not _twice.is_compiled  # Python path, callee in Python
    assert _total_twice(large) == 2.0 * large.sum()
    assert _total_twice.is_compiled and _twice.is_compiled  # compiled with the compiled callee
    assert _total_twice(small) == 2.0 * small.sum()  # once compiled, always compiled
    assert _total_twice.__name__ == "_total_twice" and _total_twice.py_func(small) == 2.0 * small.sum()
