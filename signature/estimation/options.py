"""How a trajectory is described: the closed option sets and :class:`DescribeOptions`.

One frozen value carries every choice of the describe path (smoothing chain, estimator, polyfit
window and degree, noise level, gap policy, pose) from the command line, the pipeline and class
learning to the model file (:meth:`DescribeOptions.to_json` / :meth:`DescribeOptions.from_json`
are the ``describe_options`` entry of a model NPZ). The path itself is
:func:`signature.estimation.describe_path.describe_trajectory`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from enum import StrEnum
from typing import TypeVar

import numpy as np
from trajsig.signature.errors import InputError
from trajsig.signature.smoothing import JsonValue, SmoothStep, make_step, step_options

E = TypeVar("E", bound=StrEnum)


class Estimator(StrEnum):
    """Signature estimators (:mod:`signature.estimation.describe`)."""

    POLYFIT = "polyfit"
    JOINT = "joint"


class GapPolicy(StrEnum):
    """What to describe when gaps longer than ``max_gap`` split a trajectory.

    ``fill``: such a gap is an error; ``longest``: the longest segment between them; ``all``:
    every segment (in time order).
    """

    FILL = "fill"
    LONGEST = "longest"
    ALL = "all"


class Pose(StrEnum):
    """The start pose stored with a signature.

    ``frenet``: the estimator's Frenet frame at the first sample; ``fitted``: the rigid pose whose
    reproduction retraces the described positions (:func:`reproduce.pose.with_fitted_pose`).
    """

    FITTED = "fitted"
    FRENET = "frenet"


def member(kind: type[E], value: str, what: str) -> E:
    """``value`` as a member of the enum ``kind``; InputError naming ``what`` and the choices."""
    try:
        return kind(value)
    except ValueError:
        raise InputError(f"{what} must be one of {', '.join(kind)}, got {value!r}") from None


DESCRIBE_KEYS = ("estimator", "window", "degree", "sign_continuous", "max_gap", "noise", "smooth",
                 "gaps", "pose", "max_rel_se")
MAX_REL_SE = math.inf
"""Default ``max_rel_se``: no uncertainty cut, τ is NaN only where it is undefined (κ = 0, stops).

A finite value R makes τ NaN where its standard error exceeds R × √(κ² + τ²). Measured on the
demo (118 samples): R = 0.5 left τ defined on 45 % of the samples and the faithful reproduction
39.6 mm RMS off the track; R = ∞ keeps τ everywhere it is defined and gives 4.4 mm."""
"""Keys of the JSON form (:meth:`DescribeOptions.to_json`)."""


@dataclass(frozen=True)
class DescribeOptions:
    """Every setting of the describe path (smooth → split at gaps → describe → pose).

    Attributes:
        estimator: ``polyfit`` or ``joint``.
        smooth: smoothing steps applied first, in order (empty: none).
        window: fixed polyfit window in samples (odd ≥ 3), None: chosen from the noise level. A
            window longer than the described segment is shortened to the longest odd one that
            fits (at least 7 samples).
        degree: fixed polyfit degree (≥ 4), None: chosen.
        noise: position-noise σ_p in L, None: estimated.
        sign_continuous: signed κ, continuous through inflections.
        max_gap: runs of up to this many lost samples are filled (PCHIP, flagged ``filled``).
        gaps: what to describe when longer gaps split the trajectory (:class:`GapPolicy`).
        pose: the start pose stored (:class:`Pose`); ``fitted`` needs the reproduction stage,
            so it is applied by :func:`reproduce.describe.describe_posed`.
        max_rel_se: polyfit τ, τ_s are NaN where the standard error of τ exceeds this ×
            √(κ² + τ²) (``inf``: keep every defined τ).
    """

    estimator: Estimator = Estimator.POLYFIT
    smooth: tuple[SmoothStep, ...] = ()
    window: int | None = None
    degree: int | None = None
    noise: float | None = None
    sign_continuous: bool = False
    max_gap: int = 3
    gaps: GapPolicy = GapPolicy.LONGEST
    pose: Pose = Pose.FRENET
    max_rel_se: float = MAX_REL_SE

    def __post_init__(self) -> None:
        object.__setattr__(self, "estimator", member(Estimator, self.estimator, "estimator"))
        object.__setattr__(self, "gaps", member(GapPolicy, self.gaps, "gap policy"))
        object.__setattr__(self, "pose", member(Pose, self.pose, "pose"))
        object.__setattr__(self, "smooth", tuple(self.smooth))
        if int(self.max_gap) != self.max_gap or self.max_gap < 0:
            raise InputError(f"max_gap must be a non-negative integer, got {self.max_gap}")
        object.__setattr__(self, "max_gap", int(self.max_gap))
        for name in ("window", "degree"):
            v = getattr(self, name)
            if v is not None:
                if isinstance(v, bool) or int(v) != v:
                    raise InputError(f"describe option {name!r} must be an integer, got {v!r}")
                object.__setattr__(self, name, int(v))
        if self.noise is not None and not (np.isfinite(self.noise) and self.noise >= 0):
            raise InputError(f"noise must be a non-negative number, got {self.noise}")
        if isinstance(self.max_rel_se, bool) or not (float(self.max_rel_se) > 0):
            raise InputError(f"max_rel_se must be a positive number (or inf), got {self.max_rel_se!r}")
        object.__setattr__(self, "max_rel_se", float(self.max_rel_se))

    def to_json(self) -> dict[str, JsonValue | list[list[str | dict[str, JsonValue]]]]:
        """The JSON form: ``estimator`` and ``max_gap`` always, the other keys when not default;
        ``smooth`` as ``[[name, {non-default options}], ...]``."""
        out: dict[str, JsonValue | list[list[str | dict[str, JsonValue]]]] = {
            "estimator": str(self.estimator), "max_gap": self.max_gap}
        default = DescribeOptions()
        for key in ("window", "degree", "noise", "sign_continuous", "max_rel_se"):
            if getattr(self, key) != getattr(default, key):
                out[key] = getattr(self, key)
        if self.smooth:
            out["smooth"] = [[str(s.method), step_options(s)] for s in self.smooth]
        for key in ("gaps", "pose"):
            if getattr(self, key) != getattr(default, key):
                out[key] = str(getattr(self, key))
        return out

    @classmethod
    def from_json(cls, data: Mapping[str, object] | None) -> DescribeOptions:
        """Options from their JSON form (unknown keys and malformed ``smooth`` raise InputError)."""
        d = dict(data or {})
        unknown = set(d) - set(DESCRIBE_KEYS)
        if unknown:
            raise InputError(f"unknown describe option(s): {', '.join(sorted(unknown))}")
        smooth = d.pop("smooth", None) or ()
        try:
            pairs = [(str(name), dict(o)) for name, o in smooth]  # type: ignore[union-attr]
        except (TypeError, ValueError):
            raise InputError(f"describe option 'smooth' must be a list of [name, options] pairs, "
                             f"got {smooth!r}") from None
        steps = tuple(make_step(name, o) for name, o in pairs)
        try:
            return cls(smooth=steps, **d)  # type: ignore[arg-type]
        except TypeError as e:
            raise InputError(f"bad describe options {d!r}: {e}") from None

    def replace(self, **changes: object) -> DescribeOptions:
        """A copy with some fields changed (validated again)."""
        import dataclasses

        return dataclasses.replace(self, **changes)  # type: ignore[arg-type]

