"""The helimap Python module (docs/python.md), run by pytest from Debian inside the suite.

A wall scanned from a sensor that sways in front of it is mapped with map_rays (the vehicle's
pipeline), queried, saved, loaded back, and the saved file asked the same queries through
helimap-mapctl: the module answers what the tool answers.
"""
import json
import math
import os
import subprocess

import numpy as np
import pytest

import helimap

BIN = os.environ.get("HELIMAP_BIN_DIR", "build/bin")
WALL_NORTH = 12.25  # mid-cell: an end point on a cell face could fall either side


def wall_rays(sweeps=40):
    """Rays from a sensor near (0, 0, -5.25) to a wall at north = WALL_NORTH (east -15..15, down -10..0)."""
    origins, ends, hits, times = [], [], [], []
    t = 0.0
    for s in range(sweeps):
        o = np.array([0.1 * math.sin(s), 0.2 * math.cos(0.7 * s), -5.25])  # mid-cell in z
        for az in np.radians(np.linspace(-50, 50, 101)):
            for el in np.radians([-12, -6, 0, 6, 12]):
                d = np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)])
                r = (WALL_NORTH - o[0]) / d[0]
                e = o + r * d
                origins.append(o)
                ends.append(e)
                hits.append(abs(e[1]) < 15 and -10 < e[2] < 0)
                times.append(t)
                t += 0.002
    return np.array(origins), np.array(ends), np.array(hits), np.array(times)


@pytest.fixture(scope="module")
def wall():
    o, e, h, t = wall_rays()
    return helimap.map_rays(o, e, h, times=t)


def mapctl(*args):
    out = subprocess.run([os.path.join(BIN, "helimap-mapctl"), *map(str, args), "--json"], check=True,
                         capture_output=True, text=True).stdout
    return json.loads(out)


def test_the_wall_is_occupied_the_space_before_it_free(wall):
    assert wall.leaf_count > 100
    assert wall.min_cell_size == 0.5
    assert wall.at((WALL_NORTH + 0.2, 0.0, -5.25))["value"] > 0
    free = wall.at((6.0, 0.0, -5.25))
    assert free["value"] < 0
    assert all(lo < hi for lo, hi in zip(free["lo"], free["hi"]))
    assert wall.at((1e4, 0, 0)) is None  # outside the map
    d = wall.ray((0.0, 0.0, -5.25), (1.0, 0.0, 0.0), 40.0)
    assert d == pytest.approx(WALL_NORTH, abs=0.6)
    assert wall.ray((0.0, 0.0, -5.25), (-1.0, 0.0, 0.0), 40.0) is None  # nothing behind the sensor
    c = wall.clearance((6.0, 0.0, -5.25), 20.0)
    assert c == pytest.approx(WALL_NORTH - 6.0, abs=0.8)
    b = wall.box((0, -10, -8), (14, 10, -2))
    assert b["occupied"] > 0 and b["free"] > 0
    assert b["occupied_volume_m3"] > 10


def test_leaves_come_as_numpy_arrays(wall):
    lo, hi, value = wall.leaves()
    assert lo.shape == hi.shape and lo.shape[1] == 3 and value.shape == (lo.shape[0],)
    assert lo.dtype == np.float64 and value.dtype == np.int32
    assert (lo < hi).all() and (value > 0).all()
    centres = (lo + hi) / 2
    # the wall, where the rays ended: within a cell of it
    assert np.abs(centres[:, 0] - WALL_NORTH).max() < 1.0
    lo_f, _, value_f = wall.leaves(include_free=True)
    assert len(value_f) > len(value) and (value_f < 0).any()


def test_a_path_along_the_wall(wall):
    path = wall.plan((6.0, -4.0, -5.25), (6.0, 4.0, -5.25), clearance=1.0)
    assert path.shape[1] == 3 and len(path) >= 2
    assert path[0] == pytest.approx([6.0, -4.0, -5.25], abs=0.75)
    assert path[-1] == pytest.approx([6.0, 4.0, -5.25], abs=0.75)
    # through the wall: none
    assert wall.plan((6.0, 0.0, -5.25), (20.0, 0.0, -5.25), clearance=1.0) is None


def test_saved_and_loaded_it_answers_as_helimap_mapctl(wall, tmp_path):
    path = str(tmp_path / "wall.hmap")
    wall.save(path)
    back = helimap.load(path)
    assert back.leaf_count == wall.leaf_count
    for a, b in zip(wall.leaves(include_free=True), back.leaves(include_free=True)):
        assert np.array_equal(a, b)
    p = (WALL_NORTH + 0.2, 0.0, -5.25)
    assert mapctl("at", path, *p)["value"] == back.at(p)["value"]
    r = mapctl("ray", path, 0.0, 0.0, -5.25, 1.0, 0.0, 0.0, "--max-range", 40)
    assert r["hit"] and r["distance_m"] == pytest.approx(back.ray((0.0, 0.0, -5.25), (1, 0, 0), 40.0), abs=1e-5)
    bx = mapctl("box", path, 0, -10, -8, 14, 10, -2)
    mine = back.box((0, -10, -8), (14, 10, -2))
    assert (bx["occupied"], bx["free"], bx["unknown"]) == (mine["occupied"], mine["free"], mine["unknown"])
    cl = mapctl("clearance", path, 6.0, 0.0, -5.25, "--radius", 20)
    assert cl["clearance_m"] == pytest.approx(back.clearance((6.0, 0.0, -5.25), 20.0), abs=1e-5)


def test_bad_input_raises_value_error_naming_it(tmp_path):
    with pytest.raises(ValueError, match="no such file"):
        helimap.load(str(tmp_path / "none.hmap"))
    bad = tmp_path / "bad.hmap"
    bad.write_bytes(b"HELIMAP" + bytes(50))
    with pytest.raises(ValueError):
        helimap.load(str(bad))
    o, e, h, _ = wall_rays(1)
    with pytest.raises(ValueError, match="origins"):
        helimap.map_rays(o[:, :2], e, h)
    with pytest.raises(ValueError, match="same number"):
        helimap.map_rays(o[:-1], e, h)
    nan = o.copy()
    nan[3, 1] = float("nan")
    with pytest.raises(ValueError, match="row 3"):
        helimap.map_rays(nan, e, h)
    m = helimap.map_rays(o, e, h)
    with pytest.raises(ValueError, match="3 coordinates"):
        m.at((1.0, 2.0))
    with pytest.raises(ValueError):
        m.ray((0, 0, 0), (0, 0, 0), 10.0)  # no direction
