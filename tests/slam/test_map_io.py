"""ROS map_server semantics on Nav2's own loader test map, and a write/read round trip."""

from pathlib import Path

import cv2
import numpy as np
import pytest

from simulator.errors import DataError
from simulator.slam.map_io import MapInfo, OccupancyMap, map_from_probability, read_map, write_map


def _expected(shared_data: Path) -> np.ndarray:
    rows = [
        line.split()
        for line in (shared_data / "maps/testmap.expected.txt").read_text().splitlines()
        if line.strip() and not line.startswith("#")
    ]
    return np.array(rows, dtype=np.int8)  # first row = bottom of the image, as the loader emits


def test_testmap_png_matches_nav2_expected(shared_data):
    m = read_map(shared_data / "maps/testmap.yaml")
    np.testing.assert_array_equal(m.data, _expected(shared_data))
    assert m.info.resolution_m == pytest.approx(0.1)
    assert m.info.origin == pytest.approx((2.0, 3.0, 1.0))


def test_testmap_pgm_decodes_the_same(shared_data, tmp_path):
    meta = (shared_data / "maps/testmap.yaml").read_text().replace("testmap.png", str(shared_data / "maps/testmap.pgm"))
    (tmp_path / "pgm.yaml").write_text(meta)
    np.testing.assert_array_equal(read_map(tmp_path / "pgm.yaml").data, _expected(shared_data))


def test_write_read_round_trip_and_colours(shared_data, tmp_path):
    m = read_map(shared_data / "maps/testmap.yaml")
    m.data[0, 0] = -1  # bottom-left unknown
    pgm, yml = write_map(tmp_path / "out", m)
    back = read_map(yml)
    np.testing.assert_array_equal(back.data, m.data)
    raw = cv2.imread(str(pgm), cv2.IMREAD_UNCHANGED)
    assert set(np.unique(raw)) <= {0, 205, 254}
    assert raw[-1, 0] == 205  # bottom image row is row 0 of the grid
    rgb = cv2.imread(str(tmp_path / "out.png"))[..., ::-1]
    assert tuple(rgb[-1, 0]) == (0, 160, 0)  # unknown: green
    assert tuple(rgb[-1, 1]) == (255, 255, 255)  # free: white
    assert tuple(rgb[-2, 0]) == (0, 0, 0)  # occupied: black


def test_probability_thresholds():
    prob = np.array([[0.1, 0.5, 0.9, -1.0, 0.24, 0.26, 0.66]])
    m = map_from_probability(prob, 0.05, (1.0, 2.0))
    # saved with map_saver's thresholds: free below 0.25, occupied above 0.65
    np.testing.assert_array_equal(m.data, [[0, -1, 100, -1, 0, -1, 100]])


def test_saved_maps_read_back_as_saved(tmp_path):
    # The YAML carries the loader's thresholds (0.196 / 0.65): the unknown shade 205 (p = 0.196...) decodes
    # as unknown, not as free, although cells up to p = 0.25 were saved as free.
    m = map_from_probability(np.array([[0.24, 0.3, -1.0, 0.9]]), 0.05, (0.0, 0.0))
    _, yaml_path = write_map(tmp_path / "m", m)
    back = read_map(yaml_path)
    np.testing.assert_array_equal(back.data, [[0, -1, -1, 100]])
    assert back.info.free_thresh == pytest.approx(0.196)


def test_bad_files_raise_data_error(tmp_path):
    (tmp_path / "a.yaml").write_text(
        "image: nothere.png\nresolution: 0.1\norigin: [0, 0, 0]\noccupied_thresh: 0.65\nfree_thresh: 0.2\n"
    )
    with pytest.raises(DataError, match="cannot read map image"):
        read_map(tmp_path / "a.yaml")
    (tmp_path / "b.yaml").write_text("image: x.png\n")
    with pytest.raises(DataError, match="missing key 'resolution'"):
        read_map(tmp_path / "b.yaml")
    assert OccupancyMap(np.zeros((1, 1), np.int8), MapInfo(0.1)).info.mode == "trinary"
