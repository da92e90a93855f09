"""Saved timed paths: a round trip gives the same reference; bad files are refused."""

from __future__ import annotations

import json

import numpy as np
import pytest

from pinfivebar.exceptions import InvalidInputError
from pinfivebar.planning import Path, time_optimal
from pinfivebar.planning.files import load_timed_path, save_timed_path


def test_round_trip(tutorial_robot, tmp_path):
    path = Path.through([[0.273, 0.273], [0.273, 0.173], [0.073, 0.173]], blend=0.03)
    timed = time_optimal(tutorial_robot, path, torque_limit=0.5, start_time=0.25)
    file = save_timed_path(timed, tmp_path / "cycle.json", info={"torque_limit": 0.5})
    loaded = load_timed_path(file)
    t = np.linspace(0.0, timed.end_time + 0.1, 777)
    for a, b in zip(timed.sample(t), loaded.sample(t), strict=True):
        np.testing.assert_array_equal(a, b)
    assert loaded.duration == timed.duration and loaded.start_time == 0.25
    assert json.loads(file.read_text())["info"] == {"torque_limit": 0.5}


@pytest.mark.parametrize("text, match", [
    ("not json", "cannot read"),
    ('{"format": "other"}', "not a saved timed path"),
    ('{"format": "pinfivebar-timed-path-1", "path": {}}', "incomplete or invalid"),
    ('{"format": "pinfivebar-timed-path-1", "path": {"points": [[0, 0], [1, 1]], '
     '"blends": [], "space": "task"}, "s": [0, 1], "speed": [0, 0], "times": [1, 0]}',
     "invalid"),
])
def test_bad_files(tmp_path, text, match):
    file = tmp_path / "bad.json"
    file.write_text(text)
    with pytest.raises(InvalidInputError, match=match):
        load_timed_path(file)


def test_missing_file(tmp_path):
    with pytest.raises(InvalidInputError, match="cannot read"):
        load_timed_path(tmp_path / "none.json")
