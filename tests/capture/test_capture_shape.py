"""Shape of the capture and calibration packages (issue 11): small modules, short functions,
one status enum, package faces that re-export their public names."""

from __future__ import annotations

import ast

import numpy as np
import pytest
import trajsig.calibration as calibration
import trajsig.capture as capture
from repo_paths import REPO_ROOT
from trajsig.capture.records import RECORD_FIELDS, FrameRecord, RecordTable
from trajsig.capture.status import TrackStatus

ROOT = REPO_ROOT


@pytest.mark.parametrize("pkg", ["capture", "calibration"])
def test_no_long_modules_or_functions(pkg: str) -> None:
    for f in sorted((ROOT / pkg).glob("*.py")):
        text = f.read_text(encoding="utf-8")
        assert text.count("\n") <= 500, f"{f.name} has more than 500 lines"
        for node in ast.walk(ast.parse(text)):
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                n = node.end_lineno - node.lineno + 1
                assert n <= 100, f"{f.name}:{node.name} has {n} lines"


def test_status_codes_are_the_file_contract() -> None:
    assert [int(s) for s in TrackStatus] == [0, 1, 2, 3, 4, 5]
    assert TrackStatus(4).label == "epipolar constraint broken"
    assert TrackStatus(1).short == "lost L"
    assert len({s.label for s in TrackStatus}) == 6 and len({s.short for s in TrackStatus}) == 6
    assert TrackStatus.of_views(False, False) is TrackStatus.TRACKED
    assert TrackStatus.of_views(True, False) is TrackStatus.LOST_LEFT
    assert TrackStatus.of_views(False, True) is TrackStatus.LOST_RIGHT
    assert TrackStatus.of_views(True, True) is TrackStatus.LOST_BOTH


def test_record_table_reads_back_named_columns() -> None:
    tab = RecordTable()
    for k in range(3):
        tab.add(FrameRecord(t=k / 30, frame=k, u_left=10.0 + k, v_left=20.0, u_right=30.0, v_right=40.0 - k,
                            conf_left=0.9, conf_right=0.8, area_left=100.0, area_right=120.0,
                            radius_left=np.nan, radius_right=5.0, status=TrackStatus(k)))
    assert len(tab) == 3 and RECORD_FIELDS[0] == "t" and "status" in RECORD_FIELDS
    np.testing.assert_array_equal(tab.uv("left")[:, 0], [10, 11, 12])
    np.testing.assert_array_equal(tab.uv("right")[:, 1], [40, 39, 38])
    np.testing.assert_array_equal(tab.column("status"), [0, 1, 2])
    assert np.isnan(tab.column("radius_left")).all()


def test_package_faces_reexport() -> None:
    for mod in (capture, calibration):
        for name in mod.__all__:
            assert hasattr(mod, name), f"{mod.__name__} lacks {name}"
    assert capture.track_stereo.__module__ == "trajsig.capture.stereo_tracking"
    assert calibration.load_rig.__module__ == "trajsig.calibration.rig_io"
