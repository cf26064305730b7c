"""GMM class signatures: row preparation, scaling, BIC fit, alignment, likelihood, NPZ files."""

from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from trajsig.signature.classes import (
    FEATURES,
    MODEL_FORMAT_VERSION,
    AsinhScaling,
    ClassModelSet,
    fit_class_model,
    fit_class_models,
    gmm_log_density,
    load_models,
    prepare_instance,
    save_models,
)
from trajsig.signature.errors import FileFormatError, InputError, TooShortError
from trajsig.signature.signature_type import Signature


def profile_sig(kappa_fn, tau_fn, *, n: int = 60, duration: float = 2.0, length: float = 1.5,
                warp: float = 0.0) -> Signature:
    """A signature with κ = kappa_fn(τ), τ = tau_fn(τ) over normalised time τ and uniform speed
    length/duration; ``warp`` bends the timing (τ_eff = τ + warp·τ(1−τ)) so the speed varies."""
    u = np.linspace(0.0, 1.0, n)
    te = u + warp * u * (1 - u)                      # normalised arc-length fraction s/ℓ
    dte = 1 + warp * (1 - 2 * u)
    h = 1e-6
    k, tau = kappa_fn(te), tau_fn(te)
    k_s = (kappa_fn(te + h) - kappa_fn(te - h)) / (2 * h) / length
    t_s = (tau_fn(te + h) - tau_fn(te - h)) / (2 * h) / length
    speed = length * dte / duration
    return Signature(t=u * duration, kappa=k, kappa_s=k_s, tau=tau, tau_s=t_s, speed=speed,
                     start=np.zeros(3), frame=np.eye(3), estimator="exact")


def bump_class(rng: np.random.Generator, n_inst: int = 8, centre: float = 0.5, spread: float = 0.0,
               noise: float = 0.02) -> list[Signature]:
    """Instances with κ = 2 + 3 exp(−((τ−c)/0.15)²) (c jittered by ``spread``), τ = 1."""
    out = []
    for _ in range(n_inst):
        c = centre + rng.uniform(-spread, spread)
        a = 1 + rng.normal(0, noise)
        out.append(profile_sig(lambda x, c=c, a=a: a * (2 + 3 * np.exp(-(((x - c) / 0.15) ** 2))),
                               lambda x: 1.0 + 0 * x, n=int(rng.integers(50, 70)),
                               duration=rng.uniform(1.5, 2.5)))
    return out


def test_scaling_roundtrip_and_median() -> None:
    rng = np.random.default_rng(1)
    x = rng.standard_cauchy((500, 5))
    sc = AsinhScaling.fit(x)
    np.testing.assert_allclose(sc.x0, np.median(np.abs(x), axis=0))
    np.testing.assert_allclose(sc.inverse(sc.forward(x)), x, rtol=1e-12, atol=1e-12)
    # log-Jacobian equals the log-determinant of the numerical derivative of the map
    row = x[:1]
    h = 1e-6
    jac = [(sc.forward(row + h * np.eye(5)[c]) - sc.forward(row - h * np.eye(5)[c]))[0, c] / (2 * h)
           for c in range(5)]
    assert sc.log_jacobian(row)[0] == pytest.approx(np.sum(np.log(jac)), rel=1e-6)
    with pytest.raises(InputError):
        AsinhScaling(np.array([1.0, 0.0, 1.0, 1.0, 1.0]))


def test_prepare_instance_units_and_imputation() -> None:
    sig = profile_sig(lambda x: 2 + x, lambda x: 0.5 + 0 * x, duration=3.0, length=1.5, warp=0.4)
    tau = sig.tau.copy()
    tau[10:20] = np.nan
    sig = sig.replace(tau=tau)
    raw = prepare_instance(sig, normalise="none")
    assert raw.duration == pytest.approx(3.0)
    assert raw.length == pytest.approx(1.5, rel=1e-3)
    np.testing.assert_allclose(raw.time, sig.t / 3.0)
    np.testing.assert_allclose(raw.values[:, 0], sig.kappa)
    # ds/dτ = v·T integrates to the length over τ ∈ [0, 1]
    assert np.trapezoid(raw.values[:, 4], raw.time) == pytest.approx(raw.length, rel=1e-12)
    assert raw.imputed[10:20].all() and not raw.imputed[:10].any()
    assert np.all(raw.values[10:20, 2] == 0.0)
    nrm = prepare_instance(sig, normalise="length", n_points=25)
    assert nrm.values.shape == (25, 5)
    np.testing.assert_allclose(nrm.time, np.linspace(0, 1, 25))
    assert np.trapezoid(nrm.values[:, 4], nrm.time) == pytest.approx(1.0, rel=2e-3)
    assert nrm.values[0, 0] == pytest.approx(2.0 * raw.length, rel=1e-9)


def test_prepare_instance_bad_input() -> None:
    sig = profile_sig(lambda x: 1 + x, lambda x: 0 * x)
    with pytest.raises(InputError, match="speed"):
        prepare_instance(sig.replace(speed=None))
    k = np.full(len(sig), np.nan)
    k[3] = 1.0
    with pytest.raises(TooShortError):
        prepare_instance(sig.replace(kappa=k))
    with pytest.raises(InputError, match="normalise"):
        prepare_instance(sig, normalise="bogus")


@settings(max_examples=15, deadline=None)
@given(delta=st.floats(0.05, 20.0), time_scale=st.floats(0.2, 5.0))
def test_length_normalised_rows_are_scale_and_tempo_invariant(delta: float, time_scale: float) -> None:
    """A copy scaled by δ in space and stretched in time has identical normalised rows."""
    sig = profile_sig(lambda x: 2 + np.sin(3 * x), lambda x: 0.3 * np.cos(2 * x), warp=0.3)
    scaled = Signature(t=sig.t * time_scale, kappa=sig.kappa / delta, kappa_s=sig.kappa_s / delta**2,
                       tau=sig.tau / delta, tau_s=sig.tau_s / delta**2,
                       speed=sig.speed * delta / time_scale)
    a = prepare_instance(sig, n_points=30)
    b = prepare_instance(scaled, n_points=30)
    np.testing.assert_allclose(b.values, a.values, rtol=1e-9, atol=1e-12)
    assert b.length == pytest.approx(a.length * delta, rel=1e-12)
    assert b.duration == pytest.approx(a.duration * time_scale, rel=1e-12)


def test_fit_recovers_profile_and_selects_by_bic() -> None:
    rng = np.random.default_rng(2)
    sigs = bump_class(rng, n_inst=8, noise=0.01)
    # a small covariance floor (the default 1e-3 favours recognition over fidelity)
    m = fit_class_model(sigs, "bump", components=(1, 6), n_points=60, reg_covar=1e-4)
    assert m.n_instances == 8
    # BIC: the chosen K has the smallest recorded BIC, and BIC decreases from K = 1
    assert m.n_components == int(m.k_values[np.argmin(m.bic)])
    assert m.bic[0] > m.bic.min()
    assert m.means.shape == (m.n_components, len(FEATURES))
    np.testing.assert_allclose(m.weights.sum(), 1.0)
    # the GMR mean of κ (de-normalised) follows the true profile
    from trajsig.reproduce.gmr import class_signature

    sig = class_signature(m)
    u = sig.t / sig.t[-1]
    truth = 2 + 3 * np.exp(-(((u - 0.5) / 0.15) ** 2))
    err = np.abs(sig.kappa - truth)
    assert np.median(err / truth) < 0.02
    assert np.max(err / truth) < 0.1


def test_alignment_sharpens_a_jittered_class() -> None:
    """Bumps at jittered times: aligned to the medoid, the class keeps the peak height."""
    from trajsig.reproduce.gmr import class_signature

    rng = np.random.default_rng(3)
    sigs = bump_class(rng, n_inst=8, spread=0.15, noise=0.0)
    plain = fit_class_model(sigs, "b", components=(1, 6), n_points=60)
    aligned = fit_class_model(sigs, "b", components=(1, 6), n_points=60, align=True)
    assert aligned.aligned and aligned.reference.shape == (60, 5)
    peak_plain = class_signature(plain).kappa.max()
    peak_aligned = class_signature(aligned).kappa.max()
    assert peak_aligned > 4.6                       # true peak 5
    assert peak_plain < peak_aligned - 0.5          # averaging unaligned bumps flattens them
    # an aligned instance scores higher than a flat profile under the aligned model
    flat = profile_sig(lambda x: 2.5 + 0 * x, lambda x: 1.0 + 0 * x)
    assert aligned.log_likelihood(sigs[0]) > aligned.log_likelihood(flat) + 5


def test_log_density_matches_sklearn() -> None:
    from sklearn.mixture import GaussianMixture

    rng = np.random.default_rng(4)
    x = np.vstack([rng.normal(0, 1, (200, 3)), rng.normal(3, 0.5, (200, 3))])
    gm = GaussianMixture(2, random_state=0).fit(x)
    np.testing.assert_allclose(gmm_log_density(gm.weights_, gm.means_, gm.covariances_, x),
                               gm.score_samples(x), rtol=1e-10, atol=1e-10)


def test_likelihood_and_model_set() -> None:
    rng = np.random.default_rng(5)
    bumps = bump_class(rng, n_inst=6)
    ramps = [profile_sig(lambda x, a=a: a * (1 + 4 * x), lambda x: -0.5 + x, n=55)
             for a in rng.uniform(0.95, 1.05, 6)]
    ms = fit_class_models(bumps + ramps, ["bump"] * 6 + ["ramp"] * 6, components=(1, 4))
    assert ms.labels == ("bump", "ramp")
    assert np.all(ms.models["bump"].scaling.x0 == ms.scaling.x0)  # shared scaling
    assert len(ms.templates) == 12
    test_bump = bump_class(rng, n_inst=1)[0]
    lb, lr = (ms.model(k).log_likelihood(test_bump) for k in ("bump", "ramp"))
    assert lb > lr + 5
    with pytest.raises(InputError, match="unknown label 'nope'"):
        ms.model("nope")


def test_too_few_instances_for_components() -> None:
    sigs = bump_class(np.random.default_rng(6), n_inst=2)
    with pytest.raises(InputError, match=r"2 instance.*fewer than the 3"):
        fit_class_model(sigs, "b", components=(3, 5))
    m = fit_class_model(sigs, "b", components=(1, 6))
    assert m.n_components <= 2 and list(m.k_values) == [1, 2]   # capped at the instance count


def test_npz_roundtrip_exact(tmp_path) -> None:
    rng = np.random.default_rng(7)
    sigs = bump_class(rng, n_inst=4)
    ms = fit_class_models(sigs, ["a", "a", "b", "b"], names=["p0", "p1", "p2", "p3"], components=(1, 2),
                          align=True, describe_options={"estimator": "polyfit"},
                          dtw_options={"window": 0.1}, metadata={"note": "test"})
    path = tmp_path / "model.npz"
    save_models(ms, path)
    back = load_models(path)
    assert back.labels == ms.labels
    assert dict(back.describe_options) == {"estimator": "polyfit"}
    assert dict(back.dtw_options) == {"window": 0.1}
    for lab in ms.labels:
        a, b = ms.models[lab], back.models[lab]
        for name in ("weights", "means", "covariances", "reference", "bic", "k_values", "start", "frame"):
            np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
        for name in ("normalise", "n_points", "aligned", "n_instances", "duration_mean", "length_mean"):
            assert getattr(a, name) == getattr(b, name)
        assert a.log_likelihood(sigs[0]) == b.log_likelihood(sigs[0])
    assert [t.name for t in back.templates] == ["p0", "p1", "p2", "p3"]
    np.testing.assert_array_equal(back.templates[2].signature.kappa, sigs[2].kappa)
    np.testing.assert_array_equal(back.templates[2].signature.speed, sigs[2].speed)
    # readable without pickles
    with np.load(path, allow_pickle=False) as z:
        assert int(z["format_version"]) == MODEL_FORMAT_VERSION
        json.loads(str(z["meta_json"]))


def test_npz_errors(tmp_path) -> None:
    with pytest.raises(FileFormatError, match="no such model file"):
        load_models(tmp_path / "missing.npz")
    other = tmp_path / "sig.npz"
    np.savez(other, t=np.arange(3.0))
    with pytest.raises(FileFormatError, match="not a trajsig class-model file"):
        load_models(other)
    ms = fit_class_models(bump_class(np.random.default_rng(8), n_inst=2), ["a", "a"], components=(1, 1))
    good = tmp_path / "m.npz"
    save_models(ms, good)
    with np.load(good, allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    arrays["format_version"] = np.array(MODEL_FORMAT_VERSION + 1)
    newer = tmp_path / "newer.npz"
    np.savez(newer, **arrays)
    with pytest.raises(FileFormatError, match=f"format version {MODEL_FORMAT_VERSION + 1}"):
        load_models(newer)
    garbage = tmp_path / "garbage.npz"
    garbage.write_bytes(b"not a zip")
    with pytest.raises(FileFormatError, match=r"garbage\.npz"):
        load_models(garbage)
    with pytest.raises(InputError):
        ClassModelSet(models={}, scaling=ms.scaling)
