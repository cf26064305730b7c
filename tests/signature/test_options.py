"""The typed options: Variant (Section-4 settings) and DescribeOptions, their JSON forms, names and
what they mean for the comparison (expected signature, pose preservation, geometry scaling)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from trajsig.reproduce.reproduce import reproduce
from trajsig.reproduce.variant import Variant
from trajsig.signature import curves
from trajsig.signature.errors import InputError
from trajsig.signature.estimation.describe_path import describe_trajectory
from trajsig.signature.estimation.options import DescribeOptions, Estimator, GapPolicy, Pose
from trajsig.signature.smoothing import MovingAverage, Wavelet, make_step
from trajsig.signature.trajectory import Trajectory

variants = st.builds(
    Variant,
    start=st.none() | st.tuples(*[st.floats(-10, 10)] * 3),
    scale=st.floats(0.1, 5.0),
    speed_gain=st.none() | st.floats(0.1, 5.0),
    resample_step=st.none() | st.floats(0.25, 3.0),
    skip_first=st.integers(0, 5), skip_last=st.integers(0, 5), reverse=st.booleans(),
    integrator=st.sampled_from(["euler", "darboux", "magnus4"]),
    speed_from=st.sampled_from(["auto", "channel", "recover", "paper"]),
)


@settings(max_examples=60, deadline=None)
@given(variants)
def test_variant_json_round_trip(v: Variant) -> None:
    text = json.dumps(v.to_json())
    assert Variant.from_json(json.loads(text)) == v
    name = v.name
    assert name and all(c.isalnum() or c in "-_" for c in name)
    assert (name == "faithful") == (v == Variant())


def test_variant_meaning() -> None:
    assert Variant().preserves_pose and not Variant().scales_geometry
    assert not Variant(scale=2.0).preserves_pose and Variant(scale=2.0).scales_geometry
    assert Variant(speed_gain=3.2).geometry_scale == pytest.approx(3.2)
    assert Variant(start=(1, 2, 3), integrator="magnus4").name == "posed_magnus4"
    assert Variant(scale=0.5, skip_first=2, skip_last=3, reverse=True).name == "scale0p5_skip2-3_reversed"
    hermite = Variant(resample_step=0.5, resample_method="hermite")
    assert hermite.name == "resample0p5_resample-method-hermite"
    prof = Variant(speed_profile=([0.0, 10.0], [1.0, 2.0]))
    assert prof.parameters() == {"speed_profile": "2 knots"}
    assert Variant.from_json(prof.to_json()) == prof
    order = Variant(skip_first=2, skip_last=1, reverse=True).expected_order(6)
    np.testing.assert_array_equal(order, [4, 3, 2])


def test_variant_expected_signature_is_what_reproduce_integrates() -> None:
    c = curves.trefoil(n=200)
    sig = c.signature()
    v = Variant(scale=0.5, skip_first=10, skip_last=5, reverse=True)
    want = v.expected_signature(sig)
    # κ of the scaled, cut, reversed curve is 2 κ of the original samples 194 .. 10
    np.testing.assert_allclose(want.kappa, 2.0 * sig.kappa[10:195][::-1])
    np.testing.assert_allclose(want.kappa_s, -4.0 * sig.kappa_s[10:195][::-1])
    rep = reproduce(sig, v)
    assert len(rep) == len(want)
    assert rep.arc_length() == pytest.approx(0.5 * c.trajectory.slice(10, 195).arc_length(), rel=1e-3)


@pytest.mark.parametrize("kwargs, match", [
    ({"scale": 0.0}, "scale"), ({"speed_gain": -1.0}, "speed gain"),
    ({"speed_gain": 2.0, "speed_profile": ([0.0], [1.0])}, "not both"),
    ({"frame": [1, 0, 0, 1, 0, 0]}, "parallel"), ({"start": [1, 2]}, "start point"),
    ({"integrator": "rk4"}, "integrator must be one of euler, darboux, magnus4"),
    ({"skip_first": -1}, "skip-first"), ({"length": 0.0}, "length"),
])
def test_variant_rejects_bad_settings(kwargs: dict, match: str) -> None:
    with pytest.raises(InputError, match=match):
        Variant(**kwargs)


def test_describe_options_json_and_validation() -> None:
    o = DescribeOptions(estimator="joint", smooth=(Wavelet(levels=(1,)), MovingAverage(span=5)), max_gap=2,
                        gaps="all", pose="fitted")
    assert o.estimator is Estimator.JOINT and o.gaps is GapPolicy.ALL and o.pose is Pose.FITTED
    js = o.to_json()
    assert js == {"estimator": "joint", "max_gap": 2, "smooth": [["wavelet", {"levels": [1]}],
                                                               ["moving-average", {"span": 5}]],
                  "gaps": "all", "pose": "fitted"}
    assert DescribeOptions.from_json(json.loads(json.dumps(js))) == o
    # the form learn has always written into model files
    assert DescribeOptions().to_json() == {"estimator": "polyfit", "max_gap": 3}
    assert DescribeOptions.from_json({"smooth": [["wavelet", {}]]}).smooth == (Wavelet(),)
    for bad, match in (({"smoothing": 3}, "unknown describe option"), ({"smooth": 5}, "smooth"),
                       ({"estimator": "spline"}, "estimator"), ({"max_gap": -1}, "max_gap"),
                       ({"smooth": [["median", {}]]}, "unknown smoother")):
        with pytest.raises(InputError, match=match):
            DescribeOptions.from_json(bad)
    with pytest.raises(InputError, match="unknown option"):
        make_step("moving-average", {"levels": [1]})


def test_describe_path_gap_policies() -> None:
    c = curves.helix(n=150)
    xyz = np.array(c.xyz)
    xyz[60:66] = np.nan  # a 6-sample gap > max_gap 3: segments of 60 and 84 samples
    tr = Trajectory(c.t, xyz)
    with pytest.raises(InputError, match="gap"):
        describe_trajectory(tr, DescribeOptions(gaps="fill"))
    (longest,) = describe_trajectory(tr, DescribeOptions(gaps="longest"))
    assert (longest.params["source_start"], longest.params["source_stop"], len(longest)) == (66, 150, 84)
    both = describe_trajectory(tr, DescribeOptions(gaps="all"))
    assert [len(s) for s in both] == [60, 84]
    np.testing.assert_allclose(longest.kappa[10:-10], c.kappa[76:140], rtol=1e-3)
    # a fixed window longer than the segment is shortened to the longest odd one that fits
    short = Trajectory(c.t[:20], c.xyz[:20])
    (s,) = describe_trajectory(short, DescribeOptions(window=31, degree=6))
    assert len(s) == 20 and np.all(np.isfinite(s.kappa))
