"""Atomic writes: a failed write leaves the previous file untouched and no temporary behind."""

import json

import numpy as np
import pytest

from layoutopt.files import atomic_write_json


def test_failed_write_keeps_the_old_file(tmp_path):
    path = tmp_path / "state.json"
    atomic_write_json(path, {"a": 1})
    with pytest.raises(ValueError):
        atomic_write_json(path, {"a": float("nan")})  # NaN is not valid JSON
    assert json.loads(path.read_text()) == {"a": 1}
    assert [p.name for p in tmp_path.iterdir()] == ["state.json"]


def test_numpy_values_and_exact_floats(tmp_path):
    x = np.random.default_rng(0).normal(size=5)
    atomic_write_json(tmp_path / "x.json", {"x": x, "n": np.int64(3)})
    back = json.loads((tmp_path / "x.json").read_text())
    assert back["n"] == 3 and np.array_equal(np.array(back["x"]), x)
