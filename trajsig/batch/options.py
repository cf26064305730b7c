"""The ``trajsig run`` options a batch passes to every row, their checks and settings digest."""

from __future__ import annotations

import argparse
import hashlib
import json
from collections.abc import Mapping
from pathlib import Path

from trajsig import __version__
from trajsig.batch.manifest import (
    PER_ROW_DESTS,
)
from trajsig.distributed import (
    one_line,
)
from trajsig.pipeline.json_types import Json, JsonDict
from trajsig.signature.errors import InputError

# --------------------------------------------------------------------------------------------
# `trajsig run` options
# --------------------------------------------------------------------------------------------

class _OneParser:
    """Stands in for argparse's sub-parsers so ``trajsig.commands.run.register`` builds its
    parser here (``trajsig batch`` takes every ``run`` option without copying their list)."""

    def __init__(self) -> None:
        self.parser: argparse.ArgumentParser | None = None

    def add_parser(self, name: str, **kwargs: object) -> argparse.ArgumentParser:
        self.parser = argparse.ArgumentParser(prog=f"trajsig {name}", add_help=False)
        return self.parser


def run_parser() -> argparse.ArgumentParser:
    """``trajsig run``'s own argument parser."""
    from trajsig.commands import run as run_cmd

    sub = _OneParser()
    run_cmd.register(sub)  # type: ignore[arg-type]
    assert sub.parser is not None
    return sub.parser


def add_run_options(parser: argparse.ArgumentParser) -> None:
    """Add every ``trajsig run`` option except the per-recording ones (``--left``, ``--right``,
    ``--rig``, ``--out``, ``--rrd``, ``--force``), in run's groups."""
    src = run_parser()
    groups = {id(a): g for g in src._action_groups for a in g._group_actions}
    made: dict[int, argparse.ArgumentParser] = {}
    for action in src._actions:
        if action.dest in PER_ROW_DESTS:
            continue
        g = groups.get(id(action))
        if g is None or g.title in ("options", "optional arguments", "positional arguments"):
            parser._add_action(action)
            continue
        if id(g) not in made:
            made[id(g)] = parser.add_argument_group(g.title, g.description)
        made[id(g)]._add_action(action)


def run_option_defaults() -> JsonDict:
    """``trajsig run``'s option defaults by destination name (``rerun``, ``estimator``...)."""
    return {a.dest: a.default for a in run_parser()._actions
            if a.dest not in PER_ROW_DESTS and a.dest != argparse.SUPPRESS}


def run_options(overrides: Mapping[str, Json] | None = None) -> JsonDict:
    """The run options: defaults with ``overrides``; unknown names raise :class:`InputError`.
    Paths among them (``speed_profile``) become absolute (the workers may have another cwd)."""
    opts = run_option_defaults()
    unknown = sorted(set(overrides or {}) - set(opts))
    if unknown:
        raise InputError(f"unknown trajsig run option(s) {', '.join(unknown)} "
                         f"(known: {', '.join(sorted(opts))})")
    opts.update(overrides or {})
    if opts.get("speed_profile"):
        opts["speed_profile"] = str(Path(opts["speed_profile"]).resolve())
    return opts


def check_run_options(opts: Mapping[str, Json]) -> None:
    """The checks ``trajsig run`` makes on its options, once, before any task is sent: its range
    checks and its option builders (tracking, smoothing, describing, the reproduction variant)."""
    from trajsig.commands import reproduce as reproduce_cmd
    from trajsig.commands import run as run_cmd

    ns = argparse.Namespace(**opts)
    if (getattr(ns, "roi_left", None) is None) != (getattr(ns, "roi_right", None) is None):
        raise InputError("give both --roi-left and --roi-right, or neither")
    if not 1 <= int(getattr(ns, "jpeg_quality", 80)) <= 100:
        raise InputError(f"--jpeg-quality must be in 1..100, got {ns.jpeg_quality}")
    if not 0 < float(getattr(ns, "image_scale", 0.5)) <= 1:
        raise InputError(f"--image-scale must be in (0, 1], got {ns.image_scale:g}")
    if getattr(ns, "max_frames", None) is not None and ns.max_frames < 1:
        raise InputError(f"--max-frames must be positive, got {ns.max_frames}")
    builders = [getattr(run_cmd, n, None) for n in ("tracking_config", "smoothing_steps", "describe_options")]
    builders.append(getattr(reproduce_cmd, "variant_from_args", None))
    for build in builders:
        if build is None:
            continue
        try:
            build(ns)
        except InputError:
            raise
        except ValueError as e:
            raise InputError(one_line(e)) from None


def settings_digest(opts: Mapping[str, Json]) -> str:
    """SHA-256 of the run options and the trajsig version (a change redoes every row)."""
    blob = json.dumps({"trajsig": __version__, "options": {k: repr(v) for k, v in sorted(opts.items())}},
                      sort_keys=True)
    return hashlib.sha256(blob.encode()).hexdigest()
