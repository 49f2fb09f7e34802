"""SIGTERM at random moments of ``quads`` and ``correspond`` (issue 24, class 4): a result of
several files (a quad mesh and its sidecar, a ``correspond`` folder) is either the previous
complete one or the new complete one afterwards, never a mix, and nothing hidden is left
(:class:`layoutopt.files.StagedResult` under :mod:`layoutopt.interrupt`'s handler)."""

from __future__ import annotations

import os
import random
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from cli_helpers import write_sphere_pair

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def inputs(tmp_path_factory):
    d = tmp_path_factory.mktemp("signal_results")
    write_sphere_pair(d)
    return d


def env() -> dict:
    return {**os.environ, "PYTHONPATH": str(REPO), "OMP_NUM_THREADS": "1"}


def snapshot(folder: Path) -> dict[str, bytes]:
    """Every entry of a folder, hidden ones too, with its bytes."""
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())}


def kill_at_random_points(args, folder: Path, previous: Path, new: Path, kills: int) -> list:
    """Run ``args`` (which write into ``folder``) ``kills`` times over a copy of ``previous``,
    each with a SIGTERM at a random moment of an uninterrupted run's span; after each, the
    folder must equal ``previous`` or ``new`` byte for byte. Returns the exit statuses."""
    t0 = time.perf_counter()
    subprocess.run(args(new), env=env(), check=True, capture_output=True)
    span = time.perf_counter() - t0
    before, after = snapshot(previous), snapshot(new)
    assert before != after
    rng = random.Random(24)
    codes = []
    for i in range(kills):
        shutil.rmtree(folder, ignore_errors=True)
        shutil.copytree(previous, folder)
        proc = subprocess.Popen(args(folder), env=env(), stdout=subprocess.DEVNULL,
                                stderr=subprocess.PIPE, text=True)  # fmt: skip
        time.sleep(rng.uniform(0.0, span))
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=120)
        assert proc.returncode in (0, 143, -signal.SIGTERM), err
        if proc.returncode == 143:
            assert err == "layoutopt: terminated (SIGTERM)\n", err
        assert snapshot(folder) in (before, after), f"kill {i}: {sorted(snapshot(folder))}"
        codes.append(proc.returncode)
    return codes


@pytest.mark.slow
def test_sigterm_during_quads_leaves_the_previous_pair_or_the_new_one(inputs, tmp_path):
    def args(folder: Path, quads: int = 600):
        return [sys.executable, "-m", "layoutopt.cli", "quads", "--mesh", str(inputs / "sphere.obj"),
                "--embedding", str(inputs / "cube.obj"), "--out", str(folder / "q.obj"),
                "--quiet", "--quads", str(quads)]  # fmt: skip

    previous = tmp_path / "previous"
    subprocess.run(args(previous, 294), env=env(), check=True, capture_output=True)
    codes = kill_at_random_points(args, tmp_path / "f", previous, tmp_path / "new", 8)
    assert 143 in codes, codes  # at least one kill landed in layoutopt's own work


@pytest.mark.slow
def test_sigterm_during_correspond_leaves_the_previous_folder_or_the_new_one(inputs, tmp_path):
    def args(folder: Path, segments: int = 4):
        return [sys.executable, "-m", "layoutopt.cli", "correspond",
                "--mesh-a", str(inputs / "sphere.obj"), "--mesh-b", str(inputs / "ellipsoid.obj"),
                "--layout", str(inputs / "cube.obj"), "--out", str(folder), "--iterations", "0",
                "--no-picture", "--segments", str(segments)]  # fmt: skip

    previous = tmp_path / "previous"
    subprocess.run(args(previous, 8), env=env(), check=True, capture_output=True)
    codes = kill_at_random_points(args, tmp_path / "f", previous, tmp_path / "new", 8)
    assert 143 in codes, codes
