"""The real data the tests read from ../shared/data is all there.

Real-data tests skip only when the whole ``shared/data`` folder is absent (a checkout without it);
when it is present, a missing or renamed dataset must fail here instead of silently skipping.
"""

from __future__ import annotations

from pathlib import Path


def test_opencv_stereo_pairs(shared_data: Path) -> None:
    root = shared_data / "stereo" / "opencv_9x6"
    left = sorted((root / "left").glob("left*.jpg"))
    right = sorted((root / "right").glob("right*.jpg"))
    assert len(left) == len(right) == 13


def test_msr_action3d_skeletons(shared_data: Path) -> None:
    root = shared_data / "trajectories" / "msr_action3d_real3d"
    files = list(root.glob("a*_s*_e*_skeleton3D.txt"))
    assert len(files) > 300
    assert (root / "a09_s01_e01_skeleton3D.txt").is_file()


def test_auslan_sign_files(shared_data: Path) -> None:
    root = shared_data / "trajectories" / "auslan_powerglove"
    assert {"adam1", "andrew1", "john1"} <= {p.name for p in root.iterdir() if p.is_dir()}
    assert len(list(root.glob("*/*.sign"))) > 3000
