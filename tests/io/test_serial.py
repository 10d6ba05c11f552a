"""The one serialiser: non-finite floats, numpy values, the format tag, atomic writes."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from bipanto.io.serial import json_ready, load_json, restore, round_trip, save_json


def test_non_finite_and_numpy_values_round_trip(tmp_path) -> None:
    data = {
        "a": [1.0, math.nan, math.inf, -math.inf],
        "b": np.array([[1.5, np.nan]]),
        "c": (np.int64(3), np.float32(0.25), np.bool_(True)),
        "d": {1: "one"},
    }
    path = tmp_path / "x.json"
    save_json(path, "bipanto-test/1", data)
    text = path.read_text(encoding="utf-8")
    assert "NaN" not in text and "Infinity" not in text  # strict JSON
    got = load_json(path, "bipanto-test/1", "test file")
    assert got["format"] == "bipanto-test/1"
    assert got["a"][0] == 1.0 and math.isnan(got["a"][1]) and got["a"][2:] == [math.inf, -math.inf]
    assert math.isnan(got["b"][0][1]) and got["b"][0][0] == 1.5
    assert got["c"] == [3, 0.25, True] and got["d"] == {"1": "one"}
    assert round_trip(data) == json.loads(json.dumps(json_ready(data)))
    assert restore(["nan", "x"])[1] == "x"


def test_the_format_tag_is_checked(tmp_path) -> None:
    path = tmp_path / "x.json"
    save_json(path, "bipanto-fit/1", {"k": 1})
    with pytest.raises(ValueError, match="not a bipanto diagnosis .*'bipanto-fit/1'"):
        load_json(path, "bipanto-diagnosis/1", "diagnosis")
    path.write_text("{not json", encoding="utf-8")
    with pytest.raises(ValueError, match=r"x.json, line 1: not JSON"):
        load_json(path, "bipanto-fit/1", "fit result")


def test_a_failed_write_keeps_the_old_file(tmp_path) -> None:
    path = tmp_path / "x.json"
    save_json(path, "bipanto-test/1", {"v": 1})

    class Unserialisable:
        pass

    with pytest.raises(TypeError):
        save_json(path, "bipanto-test/1", {"v": Unserialisable()})
    assert load_json(path, "bipanto-test/1", "test")["v"] == 1
    assert [p.name for p in tmp_path.iterdir()] == ["x.json"]
