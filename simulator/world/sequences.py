"""One door to a recorded sequence, whatever its layout: TUM RGB-D (`tum.TumSequence`) or EuRoC ASL stereo
(`euroc.StereoSequence`), real or rendered. Both give `len`, frames by index (`.rgb`, `.depth_m` or
`.right`, `.timestamp_s`), the camera (`intrinsics`, `base_T_cam`, `distortion`, `camera_type`) and the
ground truth in its own frame (`groundtruth()`)."""

from __future__ import annotations

from pathlib import Path

from simulator.errors import DataError
from simulator.world.euroc import StereoSequence, asl_root
from simulator.world.groundtruth import GroundTruth, read_tum_groundtruth
from simulator.world.tum import TumSequence

Sequence = TumSequence | StereoSequence


def is_stereo_layout(directory: Path) -> bool:
    return asl_root(Path(directory)) is not None


def open_sequence(directory: str | Path) -> Sequence:
    """The sequence in `directory`: ASL stereo if it has `mav0/cam0` and `mav0/cam1`, else TUM RGB-D."""
    directory = Path(directory)
    if not directory.is_dir():
        raise DataError(f"sequence directory not found: {directory}")
    return StereoSequence(directory) if is_stereo_layout(directory) else TumSequence(directory)


def sequence_groundtruth(seq: Sequence) -> GroundTruth | None:
    """The sequence's ground truth as it is given (TUM: the camera; EuRoC: the body, with the camera's mount)."""
    if isinstance(seq, StereoSequence):
        return seq.groundtruth()
    path = seq.groundtruth_path
    return None if path is None else read_tum_groundtruth(path)


def sequence_lists(directory: Path) -> dict[str, Path]:
    """The files that list a sequence's frames (and its calibration), by role: what names a real sequence's
    content in cache keys. TUM keeps the roles it always had (rgb, depth)."""
    root = asl_root(Path(directory))
    if root is None:
        return {"rgb": Path(directory) / "rgb.txt", "depth": Path(directory) / "depth.txt"}
    return {
        "cam0": root / "cam0" / "data.csv", "cam1": root / "cam1" / "data.csv",
        "cam0_sensor": root / "cam0" / "sensor.yaml", "cam1_sensor": root / "cam1" / "sensor.yaml",
    }


def image_folders(directory: Path) -> list[Path]:
    """The folders (or list files) whose files are a sequence's images, for a listing digest."""
    root = asl_root(Path(directory))
    if root is None:
        return [Path(directory) / "rgb.txt", Path(directory) / "rgb"]
    return [root / "cam0" / "data.csv", root / "cam0" / "data", root / "cam1" / "data"]
