"""Analytic test curves with exact signatures (docs/estimation.md, Test curves), for tests and benchmarks.

Every curve comes as a :class:`CurveTruth`: samples at times ``t`` with positions, arc length,
the exact κ, κ_s, τ, τ_s, speed ds/dt and Frenet frame. Timing is the blended minimum-jerk law
s(u) = L[(1−β)u + β(10u³ − 15u⁴ + 6u⁵)], u = t / duration (β = 0 uniform, β = 1 pure minimum
jerk with zero speed at both ends).

Parametric curves use exact derivatives r'..r'''' in the formulas of §2; curves prescribed by
κ(s), τ(s) are integrated from the Frenet–Serret ODE with DOP853 at rtol = atol = 1e-13.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.integrate import cumulative_simpson, solve_ivp
from trajsig.signature.signature_type import Signature
from trajsig.signature.trajectory import Trajectory

Derivs = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]]
"""p ↦ (r, r', r'', r''', r''''), each (n, 3), derivatives with respect to the parameter p."""

ProfileFn = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]
"""s ↦ (value, d value / ds), for prescribed κ(s) or τ(s)."""


@dataclass(frozen=True, eq=False)
class CurveTruth:
    """Samples of a curve with its exact differential invariants; all arrays (n,) or (n, 3)."""

    t: np.ndarray
    xyz: np.ndarray
    s: np.ndarray
    kappa: np.ndarray
    kappa_s: np.ndarray
    tau: np.ndarray
    tau_s: np.ndarray
    speed: np.ndarray
    T: np.ndarray
    N: np.ndarray
    B: np.ndarray

    @property
    def trajectory(self) -> Trajectory:
        return Trajectory(self.t, self.xyz)

    @property
    def length(self) -> float:
        return float(self.s[-1] - self.s[0])

    def frames(self) -> np.ndarray:
        """(n, 3, 3) Frenet frames, columns [T N B]."""
        return np.stack([self.T, self.N, self.B], axis=2)

    def signature(self) -> Signature:
        """The exact signature, with speed channel, start point and initial frame."""
        return Signature(
            t=self.t, kappa=self.kappa, kappa_s=self.kappa_s, tau=self.tau, tau_s=self.tau_s,
            speed=self.speed, start=self.xyz[0], frame=self.frames()[0], estimator="exact",
        )


def timing_law(n: int, duration: float, beta: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Sample times and the normalised arc-length fraction and its time derivative.

    Returns ``t (n,)``, ``f (n,)`` = s/L in [0, 1] and ``df (n,)`` = d(s/L)/dt in 1/s.
    """
    if n < 2 or duration <= 0 or not 0 <= beta <= 1:
        raise ValueError("timing law needs n >= 2, duration > 0 and 0 <= beta <= 1")
    t = np.linspace(0.0, duration, n)
    u = t / duration
    f = (1 - beta) * u + beta * (10 * u**3 - 15 * u**4 + 6 * u**5)
    df = ((1 - beta) + beta * (30 * u**2 - 60 * u**3 + 30 * u**4)) / duration
    return t, f, df


def _invariants(d1: np.ndarray, d2: np.ndarray, d3: np.ndarray, d4: np.ndarray):
    c = np.cross(d1, d2)
    cn = np.linalg.norm(c, axis=1)
    v = np.linalg.norm(d1, axis=1)
    q = np.einsum("ij,ij->i", c, np.cross(d1, d3))
    det3 = np.einsum("ij,ij->i", c, d3)
    det4 = np.einsum("ij,ij->i", c, d4)
    kappa = cn / v**3
    tau = det3 / cn**2
    dk = q / (cn * v**3) - 3 * cn * np.einsum("ij,ij->i", d1, d2) / v**5
    dt = det4 / cn**2 - 2 * det3 * q / cn**4
    T = d1 / v[:, None]
    B = c / cn[:, None]
    N = np.cross(B, T)
    return kappa, dk / v, tau, dt / v, T, N, B


def parametric_curve(derivs: Derivs, p0: float, p1: float, n: int = 150, duration: float = 6.0,
                     beta: float = 0.7, grid: int = 40001) -> CurveTruth:
    """Sample a parametric curve r(p), p ∈ [p0, p1], with the blended minimum-jerk timing law."""
    pg = np.linspace(p0, p1, grid)
    vg = np.linalg.norm(derivs(pg)[1], axis=1)
    sg = cumulative_simpson(vg, x=pg, initial=0.0)
    length = sg[-1]
    t, f, df = timing_law(n, duration, beta)
    s_target = f * length
    p = np.interp(s_target, sg, pg)
    # Newton refinement of p(s): S(p) from the nearest grid node by 8-point Gauss–Legendre.
    xg, wg = np.polynomial.legendre.leggauss(8)
    for _ in range(4):
        j = np.clip(np.searchsorted(pg, p) - 1, 0, grid - 2)
        a, b = pg[j], p
        mid, half = (a + b) / 2, (b - a) / 2
        nodes = mid[:, None] + half[:, None] * xg[None, :]
        sp = np.linalg.norm(derivs(nodes.ravel())[1], axis=1).reshape(nodes.shape)
        s_now = sg[j] + half * (sp @ wg)
        p = p - (s_now - s_target) / np.linalg.norm(derivs(p)[1], axis=1)
    r, d1, d2, d3, d4 = derivs(p)
    kappa, kappa_s, tau, tau_s, T, N, B = _invariants(d1, d2, d3, d4)
    return CurveTruth(t, r, s_target, kappa, kappa_s, tau, tau_s, df * length, T, N, B)


def _stack(*cols: np.ndarray) -> np.ndarray:
    return np.column_stack(cols)


def helix(a: float = 2.0, b: float = 0.5, turns: float = 1.5, **kw) -> CurveTruth:
    """Circular helix (a cos p, a sin p, b p): κ = a/(a²+b²), τ = b/(a²+b²), κ_s = τ_s = 0."""
    def d(p: np.ndarray):
        c, s, z, o = np.cos(p), np.sin(p), np.zeros_like(p), np.ones_like(p)
        return (_stack(a * c, a * s, b * p), _stack(-a * s, a * c, b * o), _stack(-a * c, -a * s, z),
                _stack(a * s, -a * c, z), _stack(a * c, a * s, z))
    return parametric_curve(d, 0.0, 2 * np.pi * turns, **kw)


def conical_helix(p0: float = 1.0, p1: float = 8.0, **kw) -> CurveTruth:
    """Conical helix (p cos p, p sin p, p)."""
    def d(p: np.ndarray):
        c, s, z, o = np.cos(p), np.sin(p), np.zeros_like(p), np.ones_like(p)
        return (_stack(p * c, p * s, p), _stack(c - p * s, s + p * c, o),
                _stack(-2 * s - p * c, 2 * c - p * s, z), _stack(-3 * c + p * s, -3 * s - p * c, z),
                _stack(4 * s + p * c, -4 * c + p * s, z))
    return parametric_curve(d, p0, p1, **kw)


def viviani(a: float = 1.0, p0: float = 0.3, p1: float = 2 * np.pi - 0.3, **kw) -> CurveTruth:
    """Viviani's curve a(1 + cos p, sin p, 2 sin(p/2))."""
    def d(p: np.ndarray):
        c, s, c2, s2 = np.cos(p), np.sin(p), np.cos(p / 2), np.sin(p / 2)
        return (a * _stack(1 + c, s, 2 * s2), a * _stack(-s, c, c2), a * _stack(-c, -s, -s2 / 2),
                a * _stack(s, -c, -c2 / 4), a * _stack(c, s, s2 / 8))
    return parametric_curve(d, p0, p1, **kw)


def trefoil(p0: float = 0.0, p1: float = 2 * np.pi, **kw) -> CurveTruth:
    """Trefoil knot (sin p + 2 sin 2p, cos p − 2 cos 2p, −sin 3p)."""
    def d(p: np.ndarray):
        s1, c1, s2, c2, s3, c3 = (np.sin(p), np.cos(p), np.sin(2 * p), np.cos(2 * p),
                                  np.sin(3 * p), np.cos(3 * p))
        return (_stack(s1 + 2 * s2, c1 - 2 * c2, -s3), _stack(c1 + 4 * c2, -s1 + 4 * s2, -3 * c3),
                _stack(-s1 - 8 * s2, -c1 + 8 * c2, 9 * s3), _stack(-c1 - 16 * c2, s1 - 16 * s2, 27 * c3),
                _stack(s1 + 32 * s2, c1 - 32 * c2, -81 * s3))
    return parametric_curve(d, p0, p1, **kw)


def frenet_serret_curve(kappa: ProfileFn, tau: ProfileFn, length: float, n: int = 150,
                        duration: float = 6.0, beta: float = 0.7,
                        start: np.ndarray | None = None, frame: np.ndarray | None = None) -> CurveTruth:
    """Curve with prescribed κ(s), τ(s), integrated from the Frenet–Serret ODE (DOP853, 1e-13).

    ``kappa`` and ``tau`` map arc length s (n,) to (value, d value/ds). ``frame`` is the initial
    [T N B] (columns), identity by default; ``start`` the initial point, the origin by default.
    """
    t, f, df = timing_law(n, duration, beta)
    s = f * length
    f0 = np.eye(3) if frame is None else np.asarray(frame, dtype=np.float64)
    r0 = np.zeros(3) if start is None else np.asarray(start, dtype=np.float64)

    def rhs(si: float, y: np.ndarray) -> np.ndarray:
        k = kappa(np.array([si]))[0][0]
        tt = tau(np.array([si]))[0][0]
        T, N, B = y[3:6], y[6:9], y[9:12]
        return np.concatenate([T, k * N, -k * T + tt * B, -tt * N])

    y0 = np.concatenate([r0, f0[:, 0], f0[:, 1], f0[:, 2]])
    sol = solve_ivp(rhs, (0.0, length), y0, method="DOP853", rtol=1e-13, atol=1e-13, t_eval=s)
    if not sol.success:  # pragma: no cover - smooth profiles always integrate
        raise RuntimeError(sol.message)
    y = sol.y.T
    k, ks = kappa(s)
    tt, ts = tau(s)
    return CurveTruth(t, y[:, 0:3], s, k, ks, tt, ts, df * length, y[:, 3:6], y[:, 6:9], y[:, 9:12])


def brief_curve(length: float = 12.0, **kw) -> CurveTruth:
    """Test curve κ = 1 + 0.3 sin s, τ = 0.5 + 0.2 cos 0.7s (docs/estimation.md, Test curves)."""
    return frenet_serret_curve(
        lambda s: (1 + 0.3 * np.sin(s), 0.3 * np.cos(s)),
        lambda s: (0.5 + 0.2 * np.cos(0.7 * s), -0.14 * np.sin(0.7 * s)),
        length, **kw,
    )


def linear_kappa_curve(alpha: float = 0.8, beta_k: float = 0.1, tau0: float = 0.3,
                       length: float = 10.0, **kw) -> CurveTruth:
    """κ(s) = α + β s, τ = τ₀ (κ_s = β, τ_s = 0)."""
    return frenet_serret_curve(
        lambda s: (alpha + beta_k * s, np.full_like(s, beta_k)),
        lambda s: (np.full_like(s, tau0), np.zeros_like(s)),
        length, **kw,
    )
