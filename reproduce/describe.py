"""The describe path with its stored pose: :func:`signature.estimation.describe_path.describe_trajectory`
followed by the pose of :class:`signature.estimation.options.Pose` (the fitted pose needs the
reproduction integrators, so it lives here rather than in ``signature``)."""

from __future__ import annotations

from collections.abc import Callable

from trajsig.reproduce.pose import with_fitted_pose
from trajsig.signature.estimation.describe_path import describe_trajectory
from trajsig.signature.estimation.options import DescribeOptions, Pose
from trajsig.signature.signature_type import Signature
from trajsig.signature.trajectory import Trajectory


def _frenet(sig: Signature) -> Signature:
    return sig


POSERS: dict[Pose, Callable[[Signature], Signature]] = {Pose.FRENET: _frenet, Pose.FITTED: with_fitted_pose}
"""Registry: pose → the function that gives a Frenet-posed signature that pose."""


def describe_posed(traj: Trajectory, options: DescribeOptions | None = None) -> list[Signature]:
    """Describe ``traj`` by ``options`` (smooth → split at gaps → describe) with the options' pose.

    Parameters
    ----------
    traj : Trajectory
        N samples (t in s, positions in L); lost samples NaN.
    options : DescribeOptions, optional
        Default :class:`DescribeOptions` () (Frenet pose, longest segment).

    Returns
    -------
    list of Signature
        As :func:`signature.estimation.describe_path.describe_trajectory`; with ``pose =
        fitted`` each signature carries the pose whose reproduction retraces its described
        positions (``params['pose'] = 'fitted'``).

    Raises
    ------
    InputError, TooShortError
        As :func:`signature.estimation.describe_path.describe_trajectory`, or a signature that
        cannot be reproduced for the pose fit.
    """
    opts = options or DescribeOptions()
    return [POSERS[opts.pose](s) for s in describe_trajectory(traj, opts)]
