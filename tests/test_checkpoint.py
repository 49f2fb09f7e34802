"""Checkpoints: one atomic file, checked on resume; a run killed at any point (between
iterations, or inside any write, the checkpoint's included) resumes to the bitwise-identical final
state of the uninterrupted run, never to a silently different one."""

from __future__ import annotations

import json
import os
import random
import signal
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from cli_helpers import write_cube_on_sphere

import layoutopt.files
from layoutopt.errors import CheckpointError
from layoutopt.optimize.checkpoint import CHECKPOINT, first_difference, read_checkpoint
from layoutopt.optimize.optimizer import Optimizer, OptimizerConfig
from layoutopt.optimize.run import optimize_run

REPO = Path(__file__).resolve().parents[1]
#: A short run that resamples (iteration 5) and checkpoints three times (4, 8, 12).
CONFIG = OptimizerConfig(iterations=12, checkpoint_every=4)


class Killed(BaseException):
    """Stands for SIGKILL in-process: no ``except Exception`` handler runs for it."""


@pytest.fixture(scope="module")
def inputs(tmp_path_factory):
    d = tmp_path_factory.mktemp("ckpt_inputs")
    write_cube_on_sphere(d)
    return d


def run(inputs, out, resume=False, config=CONFIG):
    return optimize_run(
        inputs / "sphere.obj",
        inputs / "cube.obj",
        out,
        config,
        resume=resume,
        progress=False,
        pictures=False,
    )


def final_state(out: Path) -> dict:
    """Everything a run leaves that must not depend on interruptions (timings aside)."""
    state = read_checkpoint(out)
    for rec in state["history"]:
        rec.pop("seconds")
    state.pop("config")  # checkpoint_every is the one field a resumed run may set differently
    return {
        "checkpoint": state,
        "optimized": (out / "optimized.json").read_bytes(),
        "cage": (out / "optimized.obj").read_bytes(),
        "overlay": (out / "overlay.obj").read_bytes(),
        "files": sorted(p.name for p in out.iterdir()),
    }


@pytest.fixture(scope="module")
def reference(inputs, tmp_path_factory):
    out = tmp_path_factory.mktemp("ckpt_reference") / "run"
    run(inputs, out)
    return final_state(out)


# ------------------------------------------------------------------ the file itself
def test_one_file_round_trips_the_whole_state(inputs, tmp_path):
    opt = run(inputs, tmp_path / "run")
    assert [p.name for p in (tmp_path / "run").glob("checkpoint*")] == [CHECKPOINT]
    state = read_checkpoint(tmp_path / "run")
    assert state["iteration"] == 12 and len(state["history"]) == 12
    assert state["run"]["mesh"]["sha256"] and state["run"]["threads"] == 1
    back = Optimizer.resume(tmp_path / "run", opt.last.embedding.mesh, CONFIG)
    assert back.last.embedding.to_dict() == opt.last.embedding.to_dict()
    assert np.array_equal(back.adam.m, opt.adam.m) and np.array_equal(back.adam.v, opt.adam.v)
    assert back.adam.t == opt.adam.t and back.schedule == opt.schedule
    assert back.history == json.loads(json.dumps(opt.history))
    assert back.last.evaluation.energy == opt.last.evaluation.energy


@pytest.fixture
def saved(inputs, tmp_path):
    """A folder holding the checkpoint of a 3-iteration run, and the run's mesh."""
    opt = run(inputs, tmp_path / "run", config=replace(CONFIG, iterations=3))
    return tmp_path / "run", opt.last.embedding.mesh


def rewrite(path: Path, edit) -> None:
    data = json.loads(path.read_text())
    edit(data)
    path.write_text(json.dumps(data))


@pytest.mark.parametrize(
    "damage, message",
    [
        (lambda p: p.write_bytes(p.read_bytes()[: p.stat().st_size // 2]), "not valid JSON"),
        (lambda p: p.write_bytes(b""), "not valid JSON"),
        (lambda p: p.write_bytes(bytes(range(256)) * 4), "not valid JSON"),
        (lambda p: rewrite(p, lambda d: d["state"].pop("adam")), "has no 'adam' entry"),
        (lambda p: rewrite(p, lambda d: d["state"].pop("embedding")), "has no 'embedding' entry"),
        (lambda p: rewrite(p, lambda d: d.pop("state")), "not a layoutopt-checkpoint file"),
        (lambda p: p.write_text("[1, 2]"), "not a layoutopt-checkpoint file"),
        (lambda p: rewrite(p, lambda d: d["state"].update(version=99)), "unsupported checkpoint"),
        # a changed number keeps the JSON valid: only the checksum can tell
        (lambda p: rewrite(p, lambda d: d["state"]["adam"].update(t=7)), "checksum mismatch"),
    ],
    ids=[
        "truncated",
        "empty",
        "binary",
        "no-adam",
        "no-embedding",
        "no-state",
        "list",
        "version",
        "altered",
    ],
)
def test_damaged_checkpoint_is_one_line_with_the_way_out(saved, damage, message):
    folder, mesh = saved
    path = folder / CHECKPOINT
    damage(path)
    with pytest.raises(CheckpointError) as info:
        Optimizer.resume(folder, mesh, replace(CONFIG, iterations=3))
    text = str(info.value)
    assert message in text and "\n" not in text
    assert text.startswith(str(path))
    assert text.endswith(f"delete {path} or run without --resume to start over")


def test_inconsistent_state_with_a_valid_checksum_is_refused(saved):
    """A well-formed file whose parts do not fit together (written by a broken writer)."""
    folder, mesh = saved
    state = read_checkpoint(folder)
    state["history"] = state["history"][:-1]
    with pytest.raises(CheckpointError, match="history length differs from the iteration count"):
        Optimizer.from_checkpoint(state, mesh, replace(CONFIG, iterations=3))
    state = read_checkpoint(folder)
    state["adam"]["v"] = state["adam"]["v"][:-1]
    with pytest.raises(CheckpointError, match="moments do not fit"):
        Optimizer.from_checkpoint(state, mesh, replace(CONFIG, iterations=3))


def test_resume_refuses_another_configuration_and_names_the_field(saved):
    folder, mesh = saved
    cfg = replace(CONFIG, iterations=3)
    with pytest.raises(
        CheckpointError, match=r"the checkpoint has step_max=0.0015, this run step_max=0.002;"
    ):
        Optimizer.resume(folder, mesh, replace(cfg, step_max=2e-3))
    w = replace(cfg.weights, w_align=0.5)
    with pytest.raises(CheckpointError, match=r"weights.w_align=0.1, this run weights.w_align=0.5"):
        Optimizer.resume(folder, mesh, replace(cfg, weights=w))
    # the iteration cap and the checkpoint interval pace the run without changing its iterates
    opt = Optimizer.resume(folder, mesh, replace(cfg, iterations=50, checkpoint_every=7))
    assert opt.schedule.iteration == 3


def test_first_difference():
    assert first_difference({"a": 1, "w": {"b": 2}}, {"a": 1, "w": {"b": 2}}) is None
    assert first_difference({"a": 1, "w": {"b": 2}}, {"a": 1, "w": {"b": 3}}) == (
        "the checkpoint has w.b=2, this run w.b=3"
    )
    assert (
        first_difference({"a": 1}, {"a": 1, "z": 0}) == "the checkpoint has z=(none), this run z=0"
    )
    assert first_difference({"a": 1}, {"a": 2}, skip=("a",)) is None


def test_checkpoint_at_iteration_zero_is_valid_json_for_python(inputs, tmp_path):
    """The schedule's best energy is +inf before the first iteration (the old writer crashed)."""
    opt = run(inputs, tmp_path / "run", config=replace(CONFIG, iterations=1))
    opt2 = Optimizer(opt.last.embedding, CONFIG)
    opt2.save_checkpoint(tmp_path)
    back = Optimizer.resume(tmp_path, opt.last.embedding.mesh, CONFIG)
    assert back.schedule.best_energy == float("inf") and back.history == []


# ------------------------------------------------------------------ kills at every point
def killing_step(at: int):
    """``Optimizer.step`` that dies when it starts iteration ``at``."""
    real = Optimizer.step

    def step(self):
        if self.schedule.iteration == at:
            raise Killed
        return real(self)

    return step


def killing_writer(name: str, occurrence: int, cut: str):
    """``atomic_write_bytes`` that dies in its ``occurrence``-th write of ``name``, leaving on
    disk exactly what a SIGKILL there leaves: a temporary file that is empty, half or fully
    written, not yet renamed over the target; or the target replaced, the process dead."""
    real = layoutopt.files.atomic_write_bytes
    seen = 0

    def write(path, data: bytes) -> None:
        nonlocal seen
        path = Path(path)
        if path.name == name:
            seen += 1
            if seen == occurrence:
                if cut == "renamed":
                    real(path, data)
                else:
                    keep = {"empty": 0, "half": len(data) // 2, "full": len(data)}[cut]
                    (path.parent / f".{path.name}.k1ll3d.tmp").write_bytes(data[:keep])
                raise Killed
        real(path, data)

    return write


KILLS = [
    *[("step", k, None) for k in (0, 3, 5, 9, 11)],
    *[(CHECKPOINT, g, cut) for g in (1, 2, 3) for cut in ("empty", "half", "full", "renamed")],
    ("initial.json", 1, "half"),
    ("status.json", 1, "full"),
    ("history.json", 1, "half"),
    ("status.json", 2, "renamed"),  # the very last write
]


@pytest.mark.parametrize("where, when, cut", KILLS, ids=[f"{w}-{n}-{c}" for w, n, c in KILLS])
def test_kill_then_resume_gives_the_uninterrupted_run(
    inputs, reference, tmp_path, monkeypatch, where, when, cut
):
    out = tmp_path / "run"
    with monkeypatch.context() as m:
        if where == "step":
            m.setattr(Optimizer, "step", killing_step(when))
        else:
            m.setattr(layoutopt.files, "atomic_write_bytes", killing_writer(where, when, cut))
        with pytest.raises(Killed):
            run(inputs, out)
    if (out / "status.json").is_file():
        assert json.loads((out / "status.json").read_text())["state"] in ("running", "complete")
    run(inputs, out, resume=True)
    assert final_state(out) == reference


def test_resume_of_a_complete_run_changes_nothing(inputs, reference, tmp_path):
    out = tmp_path / "run"
    run(inputs, out)
    run(inputs, out, resume=True)
    assert final_state(out) == reference


# ------------------------------------------------------------------ real SIGKILLs
def cli(inputs, out, *extra):
    return [
        sys.executable, "-m", "layoutopt.cli", "optimize",
        "--mesh", str(inputs / "sphere.obj"), "--layout", str(inputs / "cube.obj"),
        "--out", str(out), "--iterations", "40", "--quiet", "--no-pictures", *extra,
    ]  # fmt: skip


def cli_env():
    return {**os.environ, "PYTHONPATH": str(REPO), "OMP_NUM_THREADS": "1"}


def wait_for_folder(proc: subprocess.Popen, out: Path) -> None:
    """Until the command, past its imports and input checks, starts writing ``out``."""
    while not (out / "status.json").exists() and proc.poll() is None:
        time.sleep(0.005)


def run_span(args: list[str]) -> float:
    """Seconds from the results folder's start to the command's end."""
    proc = subprocess.Popen(args, env=cli_env())
    wait_for_folder(proc, Path(args[args.index("--out") + 1]))
    start = time.perf_counter()
    assert proc.wait() == 0
    return time.perf_counter() - start


@pytest.mark.slow
def test_sigkill_at_random_points_then_resume(inputs, tmp_path):
    """Real ``kill -9`` of the command at random moments of its run (each one measured from
    the moment the results folder appears), then ``--resume``: always the final state of the
    uninterrupted run."""
    ref = tmp_path / "ref"
    span = run_span(cli(inputs, ref))
    expected = final_state(ref)
    rng = random.Random(10)
    killed_running = 0
    landed = set()  # the checkpoint each kill left: none yet, or the iteration of the last one
    # At least 12 kills; on a busy machine a run can take longer or shorter than the measured
    # span, so up to 30 are made until 8 of them have hit a running optimization at 3 stages.
    for i in range(30):
        if i >= 12 and killed_running >= 8 and len(landed) >= 3:
            break
        out = tmp_path / f"k{i}"
        proc = subprocess.Popen(cli(inputs, out), env=cli_env())
        wait_for_folder(proc, out)
        time.sleep(rng.uniform(0.0, span))
        proc.send_signal(signal.SIGKILL)
        killed_running += proc.wait() == -signal.SIGKILL
        landed.add(read_checkpoint(out)["iteration"] if (out / CHECKPOINT).is_file() else None)
        subprocess.run(cli(inputs, out, "--resume"), env=cli_env(), check=True)
        assert final_state(out) == expected, f"kill {i}"
    assert killed_running >= 8  # most kills hit a running optimization ...
    assert len(landed) >= 3  # ... at different stages of it


@pytest.mark.slow
def test_sigkill_inside_the_checkpoint_write(inputs, tmp_path):
    """A real process that dies (``os._exit``, no cleanup) inside the rename of its second
    checkpoint, just before and just after it."""
    ref = tmp_path / "ref"
    subprocess.run(cli(inputs, ref), env=cli_env(), check=True)
    expected = final_state(ref)
    for when in ("before", "after"):
        out = tmp_path / when
        code = (
            "import os, sys\n"
            "real, seen = os.replace, []\n"
            "def replace(src, dst):\n"
            f"    if str(dst).endswith('{CHECKPOINT}'):\n"
            "        seen.append(dst)\n"
            "        if len(seen) == 2:\n"
            f"            {'real(src, dst); ' if when == 'after' else ''}os._exit(137)\n"
            "    real(src, dst)\n"
            "os.replace = replace\n"
            "from layoutopt.cli import main\n"
            "sys.exit(main(sys.argv[1:]))\n"
        )
        args = cli(inputs, out)[3:]
        assert subprocess.run([sys.executable, "-c", code, *args], env=cli_env()).returncode == 137
        assert read_checkpoint(out)["iteration"] == (10 if when == "before" else 20)
        subprocess.run(cli(inputs, out, "--resume"), env=cli_env(), check=True)
        assert final_state(out) == expected
