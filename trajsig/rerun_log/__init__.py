"""All Rerun logging of a trajsig run (rerun-sdk 0.46.x; recordings open in rerun 0.46).

One :class:`RunLogger` writes one ``.rrd`` recording. The entity layout is a contract that the
tests and the default blueprint rely on (world frame = left camera frame, OpenCV RDF axes):

================================  =================================================================
entity                            content
================================  =================================================================
``world``                         ``ViewCoordinates`` RDF (static)
``world/cam_left``, ``…_right``   ``Transform3D`` (right: child-from-parent R, T) + ``Pinhole``
``world/cam_*/image``             ``EncodedImage`` (JPEG) per frame
``world/cam_*/image/window``      ``Boxes2D`` tracked CamShift window per frame (cleared when lost)
``world/cam_*/image/centre``      ``Points2D`` tracked centre per frame (cleared when lost)
``world/trajectory/tracked``      ``LineStrips3D`` growing over time, split at lost samples
``world/trajectory/tracked/head`` ``Points3D`` current sample per frame (cleared when lost)
``world/trajectory/smoothed``     ``LineStrips3D`` growing over time
``world/reproduction/<name>``     ``LineStrips3D`` one entity per reproduction variant (static)
``world/reproduction/<name>/label`` ``Points3D`` the variant's name at its own point of the path
``world/frenet/{T,N,B}``          ``Arrows3D`` sub-sampled Frenet frames along the path (static)
``world/frenet/head/{T,N,B}``     ``Arrows3D`` moving Frenet frame at the current sample
``world/dtw/<name>/…``            ``LineStrips3D`` original, offset reproduction and warping lines
``signature/<channel>/<name>``    ``Scalars`` κ, κ_s, τ, τ_s, speed over ``frame``/``time``
``errors/<column>``               ``Scalars`` per-sample reprojection / epipolar error (px)
``report``                        ``TextDocument`` (markdown summary of report.json)
================================  =================================================================

A signature channel with standard errors also gets ``signature/<channel>/<name>_band``
(``Scalars``, two series: value ± 2 se).

Timelines: ``frame`` (sequence, source frame index) and ``time`` (duration, seconds).

Modules: :mod:`.entities` (names, channels, colours, :class:`ViewTrack`), :mod:`.helpers`
(pure helpers), :mod:`.blueprint` (default blueprint, eye), :mod:`.logger` (:class:`RunLogger`),
:mod:`.readback` (reading a recording back). Every name is re-exported here.
"""

from trajsig.rerun_log.blueprint import (
    HALF_FOV_DEG,
    LABEL_PUSH,
    blueprint_for,
    default_blueprint,
    eye_for,
)
from trajsig.rerun_log.entities import (
    APP_ID,
    CHANNEL_LABELS,
    ERROR_COLUMNS,
    FRAME_COLORS,
    PALETTE,
    PALETTE_NAMES,
    SIGNATURE_CHANNELS,
    SMOOTHED_COLOR,
    TRACKED_COLOR,
    VIEWS,
    ViewTrack,
    camera_entity,
    variant_color,
)
from trajsig.rerun_log.helpers import (
    encode_jpeg,
    frames_for_times,
    frenet_frames,
    growth_updates,
    rate_of,
    robust_range,
    scaled_intrinsics,
    split_strips,
    subsample_indices,
    valid_runs,
    viewer_pixels,
)
from trajsig.rerun_log.logger import (
    RunLogger,
    report_markdown,
)
from trajsig.rerun_log.readback import (
    EntitySummary,
    blueprint_count,
    last_frame,
    read_component,
    summarize_rrd,
)

__all__ = [
    "APP_ID",
    "CHANNEL_LABELS",
    "ERROR_COLUMNS",
    "FRAME_COLORS",
    "HALF_FOV_DEG",
    "LABEL_PUSH",
    "PALETTE",
    "PALETTE_NAMES",
    "SIGNATURE_CHANNELS",
    "SMOOTHED_COLOR",
    "TRACKED_COLOR",
    "VIEWS",
    "EntitySummary",
    "RunLogger",
    "ViewTrack",
    "blueprint_count",
    "blueprint_for",
    "camera_entity",
    "default_blueprint",
    "encode_jpeg",
    "eye_for",
    "frames_for_times",
    "frenet_frames",
    "growth_updates",
    "last_frame",
    "rate_of",
    "read_component",
    "report_markdown",
    "robust_range",
    "scaled_intrinsics",
    "split_strips",
    "subsample_indices",
    "summarize_rrd",
    "valid_runs",
    "variant_color",
    "viewer_pixels",
]
