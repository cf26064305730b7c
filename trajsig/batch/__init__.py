"""``trajsig batch``: many stereo recordings through ``trajsig run``, one Dask task each.

A manifest CSV (``name,left,right,rig`` + carried columns) lists the recordings; each one's
outputs go to ``OUT/<name>/`` exactly as ``trajsig run --out OUT/<name>`` writes them (staged
in a hidden sibling and renamed, so a folder is complete or absent). Rows stream into
``OUT/batch.csv`` as tasks finish; ``OUT/batch.json`` adds totals, settings and versions at the
end. Bookkeeping for re-runs lives in ``OUT/.batch/<name>.json`` (inputs' size + mtime and the
settings digest of the finished row) and ``OUT/.batch/<name>.log`` (the run's messages).

Python use (a notebook)::

    from trajsig.batch import Recording, run_batch
    from trajsig.distributed import ClusterOptions

    recs = [Recording("take1", "l1.avi", "r1.avi", "rig.yaml", {"subject": "A"})]
    summary = run_batch(recs, "out", options={"rerun": False}, cluster=ClusterOptions(workers=2))
    summary.rows   # one dict per recording, the columns of batch.csv

Modules: :mod:`.manifest` (rows, reading the manifest), :mod:`.options` (``trajsig run`` options,
settings digest), :mod:`.bookkeeping` (inputs' stamp, per-row state), :mod:`.task` (one recording),
:mod:`.driver` (:func:`run_batch`). Every name is re-exported here.
"""

from trajsig.batch.bookkeeping import (
    _dig,
    _files_of,
    _state_path,
    _write_own,
    input_stamp,
    is_done,
    outputs_complete,
    read_state,
    report_row,
)
from trajsig.batch.driver import (
    WARM_MODULES,
    BatchSummary,
    _cell,
    _json_value,
    _process,
    _RowWriter,
    _task,
    check_out_dir,
    clean_stale,
    columns,
    csv_text,
    plan_row,
    run_batch,
    versions,
    warm_up,
)
from trajsig.batch.manifest import (
    _RESERVED,
    _SAFE_NAME,
    FIGURE_COLUMNS,
    MANIFEST_COLUMNS,
    PER_ROW_DESTS,
    ROW_COLUMNS,
    SCHEMA,
    STATE_DIR,
    Recording,
    _resolve,
    check_name,
    check_recordings,
    read_manifest,
    recording,
)
from trajsig.batch.options import (
    _OneParser,
    add_run_options,
    check_run_options,
    run_option_defaults,
    run_options,
    run_parser,
    settings_digest,
)
from trajsig.batch.task import (
    _run_one,
    process_recording,
)
from trajsig.distributed import (
    ClusterOptions,
    Progress,
    TaskFailure,
    dashboard_link,
    dask_client,
    one_line,
    single_threaded,
    stream_tasks,
)

__all__ = [
    "FIGURE_COLUMNS",
    "MANIFEST_COLUMNS",
    "PER_ROW_DESTS",
    "ROW_COLUMNS",
    "SCHEMA",
    "STATE_DIR",
    "WARM_MODULES",
    "_RESERVED",
    "_SAFE_NAME",
    "BatchSummary",
    "ClusterOptions",
    "Progress",
    "Recording",
    "TaskFailure",
    "_OneParser",
    "_RowWriter",
    "_cell",
    "_dig",
    "_files_of",
    "_json_value",
    "_process",
    "_resolve",
    "_run_one",
    "_state_path",
    "_task",
    "_write_own",
    "add_run_options",
    "check_name",
    "check_out_dir",
    "check_recordings",
    "check_run_options",
    "clean_stale",
    "columns",
    "csv_text",
    "dashboard_link",
    "dask_client",
    "input_stamp",
    "is_done",
    "one_line",
    "outputs_complete",
    "plan_row",
    "process_recording",
    "read_manifest",
    "read_state",
    "recording",
    "report_row",
    "run_batch",
    "run_option_defaults",
    "run_options",
    "run_parser",
    "settings_digest",
    "single_threaded",
    "stream_tasks",
    "versions",
    "warm_up",
]
