"""Ctrl-C and SIGTERM (layoutopt.interrupt): one line, exit 128 + signal, the folder intact.

Real signals to real ``layoutopt`` processes: SIGTERM during ``optimize`` (exit 143, a true
``status.json``, the checkpoint intact, no temporary file), at random moments of a run into a
folder that holds an earlier complete result (that result or this run's, never a mix), during
the imports (no traceback) and during the interpreter's exit after success (no atexit traceback).
"""

from __future__ import annotations

import json
import os
import random
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from cli_helpers import write_cube_on_sphere

from layoutopt.interrupt import Interrupted, deferred, exit_status
from layoutopt.lock import LOCK
from layoutopt.optimize.checkpoint import CHECKPOINT, read_checkpoint
from layoutopt.optimize.run import RESULT_FILES, STATUS

REPO = Path(__file__).resolve().parents[1]
INTERRUPTED = (
    r"at iteration (\d+); resume with --resume "
    r"\((?:from iteration (\d+)|it starts over: no checkpoint yet)\)"
)


@pytest.fixture(scope="module")
def inputs(tmp_path_factory):
    d = tmp_path_factory.mktemp("signal_inputs")
    write_cube_on_sphere(d)
    return d


def command(inputs: Path, out: Path, *extra) -> list[str]:
    return [
        sys.executable, "-m", "layoutopt.cli", "optimize",
        "--mesh", str(inputs / "sphere.obj"), "--layout", str(inputs / "cube.obj"),
        "--out", str(out), "--quiet", "--no-pictures", "--w-align", "0", *extra,
    ]  # fmt: skip


def env() -> dict:
    return {**os.environ, "PYTHONPATH": str(REPO), "OMP_NUM_THREADS": "1"}


def start(args: list[str]) -> subprocess.Popen:
    # a child of a non-interactive shell may inherit SIGINT ignored: restore Python's
    return subprocess.Popen(
        args,
        env=env(),
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.default_int_handler),
    )


def wait_for(path: Path, proc: subprocess.Popen) -> None:
    while not path.exists() and proc.poll() is None:
        time.sleep(0.005)


def status(out: Path) -> dict:
    return json.loads((out / STATUS).read_text())


def temporaries(out: Path) -> list[str]:
    return sorted(p.name for p in out.glob(".*.tmp"))


def test_interrupted_carries_its_signal_and_exit_status():
    assert exit_status(Interrupted(signal.SIGTERM)) == 143
    assert exit_status(Interrupted(signal.SIGINT)) == 130
    assert exit_status(KeyboardInterrupt()) == 130
    assert str(Interrupted(signal.SIGTERM)) == "terminated (SIGTERM)"
    assert isinstance(Interrupted(signal.SIGTERM), KeyboardInterrupt)  # finally blocks see it


def test_a_signal_held_back_by_deferred_arrives_after_the_block():
    from layoutopt import interrupt

    interrupt.install()
    arrived = []
    try:
        with deferred():
            os.kill(os.getpid(), signal.SIGTERM)
            arrived.append("inside")  # not interrupted here
        time.sleep(0.01)
    except Interrupted as exc:
        arrived.append(exc.signum)
    assert arrived == ["inside", signal.SIGTERM]


def test_a_signal_inside_an_import_arrives_after_the_import(tmp_path):
    """A module whose body runs when the signal comes finishes its import (an exception raised
    inside a C extension's initialization can abort the process); the signal then ends the
    program with its one line and status."""
    (tmp_path / "slow_module.py").write_text(
        "import os, signal, time\n"
        "os.kill(os.getpid(), signal.SIGTERM)\n"
        "time.sleep(0.3)\n"
        "open('imported', 'w').close()\n"
    )
    script = (
        "import time\nfrom layoutopt import interrupt\ninterrupt.install()\n"
        "import slow_module\ntime.sleep(5)\nprint('not interrupted')\n"
    )
    run = subprocess.run(
        [sys.executable, "-c", script],
        cwd=tmp_path,
        env={**os.environ, "PYTHONPATH": os.pathsep.join([str(tmp_path), *sys.path])},
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert (tmp_path / "imported").exists()  # the module's body ran to its end
    assert run.returncode == 143 and "not interrupted" not in run.stdout
    assert run.stderr.strip() == "layoutopt: terminated (SIGTERM)"


def test_a_finalizer_that_fails_after_an_interruption_prints_nothing():
    """An object a signal left half-built fails in its finalizer when the unwound frames free it
    (llvmlite's ObjectRef.__del__ in CI's random kills): after the one line, nothing."""
    script = (
        "import gc, signal, sys\n"
        "from layoutopt.cli import _failure\n"
        "from layoutopt.interrupt import Interrupted\n"
        "class HalfBuilt:\n"
        "    def __del__(self):\n"
        "        raise AttributeError('no _as_parameter_')\n"
        "def command():\n"
        "    held = HalfBuilt()\n"
        "    raise Interrupted(signal.SIGTERM)\n"
        "try:\n"
        "    command()\n"
        "except BaseException as exc:\n"
        "    code = _failure(exc)\n"
        "gc.collect()\n"
        "sys.exit(code)\n"
    )
    run = subprocess.run(
        [sys.executable, "-c", script],
        env={**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)},
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert run.returncode == 143 and run.stderr == "layoutopt: terminated (SIGTERM)\n"


@pytest.mark.slow
@pytest.mark.parametrize("sig, code", [(signal.SIGTERM, 143), (signal.SIGINT, 130)])
def test_signal_during_optimize_is_one_line_and_status_tells_the_truth(inputs, tmp_path, sig, code):
    out = tmp_path / "run"
    proc = start(command(inputs, out, "--iterations", "400"))
    wait_for(out / CHECKPOINT, proc)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == code
    what = "terminated \\(SIGTERM\\)" if sig == signal.SIGTERM else "interrupted"
    m = re.fullmatch(f"layoutopt: {what} {INTERRUPTED}\n", err)
    assert m, err
    k, j = int(m[1]), int(m[2])
    assert j <= k and read_checkpoint(out)["iteration"] == j  # the checkpoint is intact
    st = status(out)
    assert (st["state"], st["iteration"], st["checkpoint"], st["level"]) == ("interrupted", k, j, 0)
    assert temporaries(out) == [] and not (out / LOCK).exists()
    resumed = subprocess.run([*command(inputs, out, "--iterations", "400"), "--resume"], env=env())
    assert resumed.returncode == 0
    assert status(out)["state"] == "complete"


@pytest.mark.slow
def test_sigterm_in_the_coarse_level_says_level_and_iteration(inputs, tmp_path):
    out = tmp_path / "run"
    args = command(inputs, out, "--iterations", "2000", "--coarse-faces", "200")
    args += ["--refine-iterations", "5"]
    proc = start(args)
    # the coarse level rewrites status.json every 10 iterations, with its level
    while proc.poll() is None:
        if (out / STATUS).is_file():
            try:
                if status(out)["iteration"] >= 10:
                    break
            except (ValueError, KeyError):
                pass
        time.sleep(0.01)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 143
    m = re.fullmatch(
        r"layoutopt: terminated \(SIGTERM\) at level 0, iteration (\d+); resume with --resume "
        r"\(it starts over: no checkpoint yet\)\n",
        err,
    )
    assert m, err
    st = status(out)
    assert (st["state"], st["level"], st["levels"], st["checkpoint"]) == ("interrupted", 0, 2, None)
    assert st["iteration"] == int(m[1]) >= 10


def final_files(out: Path) -> dict:
    """The result files of a folder by name, the checkpoint as its state without timings (the
    history's timings, and status.json, left out)."""
    files = {}
    for name in RESULT_FILES:
        p = out / name
        if p.is_file() and name not in (STATUS, "history.json", CHECKPOINT):
            files[name] = p.read_bytes()
    if (out / CHECKPOINT).is_file():
        state = read_checkpoint(out)
        for rec in state["history"]:
            rec.pop("seconds")
        files[CHECKPOINT] = state
    return files


def running(out: Path) -> bool | None:
    """Whether ``status.json`` says ``running`` past the start's phases, the run writing its
    results (``None`` while it cannot be read). The phases before (the start's check, its
    probe) are running too, but a kill there leaves the previous result (issue 25)."""
    try:
        st = status(out)
        return st["state"] == "running" and st["phase"] in ("start files", "iterations", "results")
    except (OSError, ValueError, KeyError):
        return None


def snapshot(out: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in out.iterdir()}


@pytest.mark.slow
def test_sigterm_at_random_points_leaves_the_previous_result_or_nothing(inputs, tmp_path):
    """A folder holds a complete run (seed 1); a run with another start (seed 2) into it gets a
    SIGTERM at a random moment. Afterwards the folder holds the previous result untouched, or
    this run's complete result, or this run's interrupted state (status ``interrupted`` at the
    iteration it reached, its checkpoint or none), never a file of the previous run beside one of
    this run's, never a temporary file or a lock; ``--resume`` then ends in the uninterrupted
    run's result."""
    old = ["--iterations", "60", "--perturb", "0.05", "--seed", "1"]
    new = ["--iterations", "60", "--perturb", "0.05", "--seed", "2"]
    ref_old, ref_new = tmp_path / "old", tmp_path / "new"
    subprocess.run(command(inputs, ref_old, *old), env=env(), check=True)
    proc = start(command(inputs, ref_new, *new))
    wait_for(ref_new / STATUS, proc)
    t0 = time.perf_counter()
    assert proc.wait() == 0
    span = time.perf_counter() - t0  # from the folder's start to the command's end
    expected = final_files(ref_new)
    assert set(final_files(ref_old)) == set(expected)
    assert all(final_files(ref_old)[n] != expected[n] for n in ("initial.json", "optimized.json"))
    rng = random.Random(24)
    outcomes = []
    for i in range(8):
        out = tmp_path / f"k{i}"
        subprocess.run(command(inputs, out, *old), env=env(), check=True)
        previous = snapshot(out)
        proc = start(command(inputs, out, *new))
        if i >= 2:  # the first two kills come during the imports and input checks
            while proc.poll() is None and not running(out):
                time.sleep(0.005)
        time.sleep(rng.uniform(0.0, 0.5 if i < 2 else span))
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=120)
        assert temporaries(out) == [] and not (out / LOCK).exists(), f"kill {i}"
        st = status(out)
        if proc.returncode == 0:
            outcome = "finished"
        elif proc.returncode == -signal.SIGTERM:  # before Python ran any of layoutopt's code
            assert err == "" and snapshot(out) == previous, f"kill {i}"
            outcome = "before"
        else:
            assert proc.returncode == 143, err
            assert "Traceback" not in err and err.count("\n") == 1, err
            if st["state"] == "complete":  # stopped before the run wrote anything
                assert err == "layoutopt: terminated (SIGTERM)\n"
                assert snapshot(out) == previous, f"kill {i}"
                outcome = "before"
            else:
                assert st["state"] == "interrupted", f"kill {i}"
                m = re.fullmatch(f"layoutopt: terminated \\(SIGTERM\\) {INTERRUPTED}\n", err)
                assert m, err
                assert st["iteration"] == int(m[1])
                ck = read_checkpoint(out)["iteration"] if (out / CHECKPOINT).is_file() else None
                assert st["checkpoint"] == ck and (m[2] is None) == (ck is None)
                # every file is this run's (a run is deterministic): none of the previous one
                left = final_files(out)
                assert all(left[n] == expected[n] for n in left if n != CHECKPOINT), f"kill {i}"
                outcome = "during"
        outcomes.append(outcome)
        if outcome != "before":
            code = subprocess.run([*command(inputs, out, *new), "--resume"], env=env()).returncode
            assert code == 0 and final_files(out) == expected, f"kill {i}"
    assert outcomes.count("during") >= 3, outcomes  # most kills hit a running optimization


def python_with_cli(code: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-c", code],
        env=env(),
        capture_output=True,
        text=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.default_int_handler),
    )


@pytest.mark.parametrize("sig, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_signal_during_the_imports_is_one_line_without_traceback(sig, code):
    # what `python -m layoutopt.cli` does, with the signal arriving while torch loads
    proc = python_with_cli(
        f"import os, signal\nimport layoutopt.cli\nos.kill(os.getpid(), {int(sig)})\nimport torch\n"
    )
    what = "terminated (SIGTERM)" if sig == signal.SIGTERM else "interrupted"
    assert (proc.returncode, proc.stderr) == (code, f"layoutopt: {what}\n")


#: A signal whose exception an import inside a C extension replaced by an ``ImportError`` that
#: does not chain it (numpy's ``PyCapsule_Import``, seen when a SIGTERM came during its import).
LOST_CHAIN = (
    "import os, signal, time\n"
    "def c_extension_import():\n"
    "    try:\n"
    "        os.kill(os.getpid(), signal.SIGTERM)\n"
    "        time.sleep(5)\n"
    "    except KeyboardInterrupt:\n"
    "        return\n"
    "c_extension_import()\n"
    "raise ImportError('PyCapsule_Import could not import module \"datetime\"')\n"
)


def test_a_signal_lost_in_an_import_error_during_the_imports_is_one_line():
    proc = python_with_cli("import layoutopt.cli\n" + LOST_CHAIN)
    assert (proc.returncode, proc.stderr) == (143, "layoutopt: terminated (SIGTERM)\n")


def test_a_signal_lost_in_an_import_error_inside_a_command_is_one_line(monkeypatch, capsys):
    from layoutopt import cli
    from layoutopt.cli import check

    def run(args):
        exec(LOST_CHAIN, {})

    monkeypatch.setattr(check, "run", run)
    code = cli.main(["check", "--mesh", "m.obj", "--layout", "c.obj"])
    assert (code, capsys.readouterr().err) == (143, "layoutopt: terminated (SIGTERM)\n")


def test_an_import_error_without_a_signal_stays_a_traceback(monkeypatch):
    from layoutopt import cli
    from layoutopt.cli import check

    def run(args):
        raise ImportError("a missing module")

    monkeypatch.setattr(check, "run", run)
    with pytest.raises(ImportError, match="a missing module"):
        cli.main(["check", "--mesh", "m.obj", "--layout", "c.obj"])


def test_ctrl_c_during_the_exit_after_success_prints_nothing(inputs, tmp_path):
    # The Ctrl-C is sent by an atexit callback registered before the command runs, so it
    # arrives among the callbacks that torch and numba registered, after main returned.
    args = command(inputs, tmp_path / "run", "--iterations", "2")[3:]
    proc = python_with_cli(
        "import atexit, os, signal, sys\n"
        "atexit.register(lambda: os.kill(os.getpid(), signal.SIGINT))\n"
        "from layoutopt.cli import main\n"
        f"sys.exit(main({args!r}))\n"
    )
    assert (proc.returncode, proc.stderr) == (0, "")
    assert status(tmp_path / "run")["state"] == "complete"
