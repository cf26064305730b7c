"""Section-4 variants checked against their geometric meaning (Wu & Li 2010, Figs. 14–24)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from trajsig.reproduce.reproduce import reproduce
from trajsig.reproduce.variant import Variant
from trajsig.reproduce.variants import (
    frame_from_tn,
    gain_at,
    resample,
    reverse_signature,
    scale_signature,
    validate_frame,
)
from trajsig.signature import curves
from trajsig.signature.errors import InputError
from trajsig.signature.matching.alignment import align

PAPER_FRAME_16 = [-0.119, 0.588, 0.8, -0.98, -0.199, 0.0]  # Fig. 16 (T, N; three decimals)


@pytest.fixture(scope="module")
def curve():
    return curves.brief_curve(n=150)


@pytest.fixture(scope="module")
def sig(curve):
    return curve.signature()


def _scale_ref(xyz, delta):
    return xyz[0] + delta * (xyz - xyz[0])


@pytest.mark.parametrize("integrator", ["darboux", "magnus4", "euler"])
@pytest.mark.parametrize("delta", [0.58, 1.7])
def test_scale_is_scaling_about_the_start(sig, integrator, delta):
    base = reproduce(sig, Variant(integrator=integrator))
    scaled = reproduce(sig, Variant(scale=delta, integrator=integrator))
    assert np.abs(scaled.xyz - _scale_ref(base.xyz, delta)).max() < 1e-12 * delta * 20
    assert abs(scaled.arc_length() / base.arc_length() - delta) < 1e-12


def test_scale_signature_invariants(sig):
    s2 = scale_signature(sig, 2.0)
    assert np.allclose(s2.kappa, sig.kappa / 2) and np.allclose(s2.kappa_s, sig.kappa_s / 4)
    assert np.allclose(s2.tau, sig.tau / 2) and np.allclose(s2.tau_s, sig.tau_s / 4)
    assert np.allclose(s2.speed, sig.speed * 2)


@pytest.mark.parametrize("integrator", ["darboux", "magnus4", "euler"])
def test_speed_gain_equals_scale(sig, integrator):
    """Eq. 14: a constant gain δ in the position update ≡ scaling by δ."""
    a = reproduce(sig, Variant(speed_gain=3.2, integrator=integrator))
    b = reproduce(sig, Variant(scale=3.2, integrator=integrator))
    assert np.abs(a.xyz - b.xyz).max() < 1e-11


def test_constant_profile_equals_constant_gain(sig):
    prof = (np.array([sig.t[0] - 1, sig.t[-1] + 1]), np.array([3.2, 3.2]))
    a = reproduce(sig, Variant(speed_profile=prof))
    b = reproduce(sig, Variant(speed_gain=3.2))
    assert np.abs(a.xyz - b.xyz).max() < 1e-12


def test_speed_profile_changes_lengths_not_turning(curve, sig):
    """Δ(t) lengthens each step by ∫Δv/∫v and leaves the frames (turning) untouched."""
    prof = (np.array([0.0, 3.0, 6.0]), np.array([1.0, 2.0, 1.0]))
    base = reproduce(sig)
    rep = reproduce(sig, Variant(speed_profile=prof))
    g = gain_at(sig.t, profile=prof)
    # step lengths follow the gained speed
    d_base = np.linalg.norm(np.diff(base.xyz, axis=0), axis=1)
    d_rep = np.linalg.norm(np.diff(rep.xyz, axis=0), axis=1)
    ratio = d_rep / d_base
    assert np.abs(ratio - 0.5 * (g[:-1] + g[1:])).max() < 2e-3
    # same step directions: the frames do not depend on the gain
    u_b = np.diff(base.xyz, axis=0) / d_base[:, None]
    u_r = np.diff(rep.xyz, axis=0) / d_rep[:, None]
    assert np.abs(u_b - u_r).max() < 1e-12


def test_profile_must_cover_span(sig):
    with pytest.raises(InputError, match="covers"):
        reproduce(sig, Variant(speed_profile=(np.array([0.0, 3.0]), np.array([1.0, 2.0]))))
    with pytest.raises(InputError, match="positive"):
        reproduce(sig, Variant(speed_profile=(np.array([0.0, 7.0]), np.array([1.0, 0.0]))))
    with pytest.raises(InputError, match="not both"):
        reproduce(sig, Variant(speed_gain=2.0, speed_profile=(np.array([0.0, 7.0]), np.array([1.0, 1.0]))))


@pytest.mark.parametrize("step", [0.5, 2.0, 0.3])
def test_resample_preserves_arc_length(sig, step):
    base = reproduce(sig)
    rep = reproduce(sig, Variant(resample_step=step))
    n = len(base)
    assert len(rep) == int(np.floor((n - 1) / step + 1e-9)) + 1
    if step == 0.5:
        assert len(rep) == 2 * n - 1
        assert np.array_equal(rep.xyz[::2], base.xyz)
    assert abs(rep.arc_length() / base.arc_length() - 1) < 5e-3
    # speed scales by the step: duration × 1/S on the same path
    dur_ratio = (rep.t[-1] - rep.t[0]) / (base.t[-1] - base.t[0])
    covered = (len(rep) - 1) * step / (n - 1)
    assert abs(dur_ratio - covered / step) < 1e-12
    v_base = base.arc_length() / (base.t[-1] - base.t[0])
    v_rep = rep.arc_length() / (rep.t[-1] - rep.t[0])
    assert abs(v_rep / v_base - step / covered * rep.arc_length() / base.arc_length()) < 1e-9


def test_resample_bad_step(sig):
    for bad in (0.0, -1.0, float("nan")):
        with pytest.raises(InputError, match="resample step"):
            reproduce(sig, Variant(resample_step=bad))


@pytest.mark.parametrize("integrator", ["darboux", "magnus4", "euler"])
def test_skip_first_is_the_matching_piece(sig, integrator):
    full = reproduce(sig, Variant(integrator=integrator))
    for k in (9, 30):
        piece = reproduce(sig, Variant(skip_first=k, integrator=integrator))
        assert len(piece) == len(sig) - k
        assert np.allclose(piece.t, sig.t[k:])
        assert np.abs(piece.xyz[0] - full.xyz[0]).max() == 0.0  # starts at the given pose
        al = align(full.xyz[k:], piece.xyz)
        # exact for the rotation-exact integrators; Euler's Eq.-9 frames drift from orthonormal,
        # so its piece differs from the full run by that drift only
        tol = 1e-3 if integrator == "euler" else 1e-9
        assert al.max < tol * full.arc_length()


def test_skip_last_is_the_prefix(sig):
    full = reproduce(sig)
    piece = reproduce(sig, Variant(skip_last=12))
    assert len(piece) == len(sig) - 12
    assert np.abs(piece.xyz - full.xyz[:-12]).max() < 1e-12


def test_skip_errors(sig):
    m = len(sig)
    with pytest.raises(InputError, match="smaller than the signature length"):
        reproduce(sig, Variant(skip_first=m))
    with pytest.raises(InputError, match="smaller than the signature length"):
        reproduce(sig, Variant(skip_last=m + 3))
    with pytest.raises(InputError, match="fewer than 2"):
        reproduce(sig, Variant(skip_first=m // 2, skip_last=m // 2))
    with pytest.raises(InputError, match="non-negative"):
        reproduce(sig, Variant(skip_first=-1))


@pytest.mark.parametrize("integrator", ["darboux", "magnus4"])
def test_reverse_is_the_original_backwards(sig, integrator):
    fwd = reproduce(sig, Variant(integrator=integrator))
    rev = reproduce(sig, Variant(reverse=True, integrator=integrator))
    assert np.abs(rev.xyz - fwd.xyz[::-1]).max() < 1e-6 * fwd.arc_length()
    assert np.allclose(np.diff(rev.t), np.diff(sig.t)[::-1])
    assert rev.t[0] == sig.t[0] and abs(rev.t[-1] - sig.t[-1]) < 1e-12


def test_reverse_of_reverse_is_original(sig):
    rr = reverse_signature(reverse_signature(sig))
    for name in ("t", "kappa", "kappa_s", "tau", "tau_s", "speed"):
        assert np.allclose(getattr(rr, name), getattr(sig, name), rtol=0, atol=1e-12)
    a = reproduce(sig)
    b = reproduce(reverse_signature(sig), Variant(reverse=True, start=sig.start, frame=sig.frame))
    assert np.abs(a.xyz - b.xyz).max() < 1e-12


def test_reversed_signature_channels(sig):
    r = reverse_signature(sig)
    assert np.array_equal(r.kappa, sig.kappa[::-1])
    assert np.array_equal(r.kappa_s, -sig.kappa_s[::-1])
    assert np.array_equal(r.tau_s, -sig.tau_s[::-1])
    assert np.array_equal(r.tau, sig.tau[::-1], equal_nan=True)
    if sig.speed is not None:
        assert np.array_equal(r.speed, sig.speed[::-1])


def test_translation_and_rotation_variants(curve, sig):
    """Figs. 14–17: start [10 20 30]; frames I and the Fig. 16 frame."""
    base = reproduce(sig)
    moved = reproduce(sig, Variant(start=[10, 20, 30]))
    assert np.abs(moved.xyz - (base.xyz - base.xyz[0] + [10, 20, 30])).max() < 1e-12
    f16 = validate_frame(PAPER_FRAME_16)
    rot = reproduce(sig, Variant(frame=f16, start=[10, 20, 30]))
    r = f16 @ sig.frame.T  # maps the own frame onto the new one
    assert np.abs(rot.xyz - ((base.xyz - base.xyz[0]) @ r.T + [10, 20, 30])).max() < 1e-10
    ident = reproduce(sig, Variant(frame=np.eye(3)))
    assert np.allclose(np.diff(ident.xyz[:2], axis=0)[0] / np.linalg.norm(np.diff(ident.xyz[:2], axis=0)),
                       [1, 0, 0], atol=5e-2)


def test_frame_validation():
    f = frame_from_tn(PAPER_FRAME_16[:3], PAPER_FRAME_16[3:])
    assert np.abs(f.T @ f - np.eye(3)).max() < 1e-15
    assert np.allclose(f[:, 2], [0.159, -0.784, 0.6], atol=2e-3)  # the paper's B(1)
    with pytest.raises(InputError, match="parallel"):
        validate_frame([1, 0, 0, 2, 0, 0])
    with pytest.raises(InputError, match="not orthonormal"):
        validate_frame([1, 0, 0, 0.5, 0.5, 0])
    with pytest.raises(InputError, match="not orthonormal"):
        validate_frame([1.1, 0, 0, 0, 1, 0])
    with pytest.raises(InputError, match="left-handed"):
        validate_frame(np.diag([1.0, 1.0, -1.0]))
    with pytest.raises(InputError, match="not orthonormal"):
        validate_frame(np.diag([1.0, 2.0, 1.0]))


def test_bad_scale(sig):
    for bad in (0.0, -1.7, float("inf")):
        with pytest.raises(InputError, match="scale"):
            reproduce(sig, Variant(scale=bad))


def test_helix_variants_exact():
    """On a constant-speed helix every variant is exact: scale 1.7 is the scaled helix."""
    c = curves.helix(n=100, beta=0.0)
    big = curves.helix(a=2.0 * 1.7, b=0.5 * 1.7, n=100, beta=0.0)
    rep = reproduce(c.signature(), Variant(scale=1.7, start=big.xyz[0], frame=big.frames()[0]))
    assert np.abs(rep.xyz - big.xyz).max() < 1e-9 * big.length


@settings(max_examples=10, deadline=None)
@given(delta=st.floats(0.1, 10.0), step=st.floats(0.25, 3.0), k=st.integers(0, 40))
def test_variant_properties(sig, delta, step, k):
    """Scale commutes with skip and resampling; resampling keeps the points on the polyline."""
    a = reproduce(sig, Variant(scale=delta, skip_first=k, resample_step=step))
    b = resample(reproduce(sig, Variant(skip_first=k)), step)
    assert np.abs(a.xyz - _scale_ref(b.xyz, delta)).max() < 1e-10 * delta * 20
    assert len(a) == int(np.floor((len(sig) - k - 1) / step + 1e-9)) + 1


def test_hermite_resampling_stays_on_the_curve():
    """Quintic-Hermite resampling of a constant-speed helix: every new point is on the helix."""
    a, b = 2.0, 0.5
    c = curves.helix(a=a, b=b, n=100, beta=0.0)
    base = reproduce(c.signature())
    rep = reproduce(c.signature(), Variant(resample_step=0.5, resample_method="hermite"))
    assert len(rep) == 2 * len(base) - 1
    assert np.abs(rep.xyz[::2] - base.xyz).max() < 1e-12
    radius = np.hypot(rep.xyz[:, 0], rep.xyz[:, 1])
    phase = np.unwrap(np.arctan2(rep.xyz[:, 1], rep.xyz[:, 0]))
    assert np.abs(radius - a).max() < 1e-8
    assert np.abs(phase - rep.xyz[:, 2] / b).max() < 1e-8
    # midpoints halve each step's arc length: uniform spacing at constant speed
    seg = np.linalg.norm(np.diff(rep.xyz, axis=0), axis=1)
    assert np.ptp(seg) < 1e-9
    lin = reproduce(c.signature(), Variant(resample_step=0.5))
    assert np.abs(np.hypot(lin.xyz[:, 0], lin.xyz[:, 1]) - a).max() > 1e-4  # chords cut inside


def test_hermite_resampling_smooth_spacing(sig):
    rep = reproduce(sig, Variant(resample_step=0.5, resample_method="hermite"))
    base = reproduce(sig)
    assert abs(rep.arc_length() / base.arc_length() - 1) < 1e-3
    seg = np.linalg.norm(np.diff(rep.xyz, axis=0), axis=1)
    # no per-step stairs: spacing changes smoothly (second differences ≪ first differences)
    assert np.abs(np.diff(seg, 2)).max() < 0.05 * np.abs(np.diff(seg)).max()
    with pytest.raises(InputError, match="resample method"):
        reproduce(sig, Variant(resample_step=0.5, resample_method="spline"))
