"""``trajsig batch``: ``trajsig run`` over the recordings of a manifest, on Dask."""

from __future__ import annotations

import argparse
import sys

from trajsig.cli_common import add_cluster_arguments, cluster_options

HELP = "run the whole chain on every recording of a manifest, in parallel on Dask (one machine or a cluster)"


def register(subparsers: argparse._SubParsersAction) -> None:
    from trajsig.batch import add_run_options

    p = subparsers.add_parser(
        "batch", help=HELP,
        description="Process every stereo recording of MANIFEST (a CSV with the header "
        "name,left,right,rig, paths relative to its folder; further columns such as label or "
        "subject are carried into the summary) as `trajsig run` does, one Dask task per recording. "
        "DIR/<name>/ gets the files `trajsig run --out DIR/<name>` writes; DIR/batch.csv gets one "
        "row per recording as it finishes (name,status,seconds,frames,tracked,error, the carried "
        "columns, the main report figures) and DIR/batch.json the same plus totals, settings and "
        "versions. Re-running skips recordings whose outputs are complete and whose inputs and "
        "settings are unchanged (status skipped), so an interrupted batch resumes. Exit status 1 "
        "when any recording failed. Every `trajsig run` option applies to all recordings.",
    )
    p.add_argument("manifest", metavar="MANIFEST", help="CSV: name,left,right,rig[,carried columns...]")
    p.add_argument("--out", required=True, metavar="DIR",
                   help="output directory: new, empty, or an earlier batch's (resumed)")
    add_cluster_arguments(
        p, title="Dask", shared="the inputs and DIR",
        workers_help="local worker processes, one thread each (default: the number of cores)")
    p.add_argument("--force", action="store_true",
                   help="redo every recording, and write into a non-empty DIR that holds no earlier batch")
    add_run_options(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from trajsig.batch import read_manifest, run_batch, run_option_defaults
    from trajsig.distributed import Progress

    recordings = read_manifest(args.manifest)
    options = {k: getattr(args, k) for k in run_option_defaults() if hasattr(args, k)}
    cluster = cluster_options(args, local_by_default=True)

    def say(msg: str) -> None:
        prog.say(msg)

    with Progress(len(recordings), "trajsig batch: ", stream=sys.stderr) as prog:
        summary = run_batch(recordings, args.out, options=options, cluster=cluster, force=args.force,
                            progress=prog, say=say)
    t = summary.totals
    print(f"trajsig batch: {t['ok']} ok, {t['skipped']} skipped, {t['error']} error(s) of "
          f"{t['recordings']} recording(s) in {t['wall_seconds']:.1f} s -> {summary.csv_path}")
    if not summary.ok:
        for r in summary.rows:
            if r["status"] == "error":
                print(f"trajsig batch: error: {r['name']}: {r['error']}", file=sys.stderr)
        return 1
    return 0
