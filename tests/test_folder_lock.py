"""One writer per results folder (layoutopt.lock), and what ``optimize`` does with it: a second
run refuses in one line naming the owner, a stale lock is taken over with a notice, ``--resume``
never continues a folder another run is writing, and a smaller iteration cap is refused."""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
from cli_helpers import cli, write_cube_on_sphere

from layoutopt.lock import LOCK, FolderBusy, FolderLock
from layoutopt.optimize.checkpoint import CHECKPOINT, read_checkpoint, shrunk_cap
from layoutopt.optimize.run import STATUS

REPO = Path(__file__).resolve().parents[1]
HOST = socket.gethostname()


def dead_pid() -> int:
    """The pid of a process that has exited (and been reaped)."""
    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()
    return proc.pid


def write_lock(folder: Path, pid: int, host: str = HOST) -> None:
    (folder / LOCK).write_text(json.dumps({"pid": pid, "host": host, "command": "optimize"}))


def test_a_held_lock_refuses_a_second_holder_naming_the_owner(tmp_path):
    with FolderLock(tmp_path, "optimize"):
        owner = json.loads((tmp_path / LOCK).read_text())
        assert owner == {"pid": os.getpid(), "host": HOST, "command": "optimize"}
        with pytest.raises(FolderBusy) as exc:
            FolderLock(tmp_path, "correspond").acquire()
    assert str(exc.value) == (
        f"{tmp_path}: in use by layoutopt optimize (pid {os.getpid()} on {HOST}) "
        f"(lock {tmp_path / LOCK}; remove it if that run is gone)"
    )
    assert not (tmp_path / LOCK).exists()  # released on leaving the block


def test_a_stale_lock_of_this_host_is_taken_over_with_a_notice(tmp_path, capsys):
    pid = dead_pid()
    write_lock(tmp_path, pid)
    with FolderLock(tmp_path, "optimize"):
        assert json.loads((tmp_path / LOCK).read_text())["pid"] == os.getpid()
    assert capsys.readouterr().err == (
        f"layoutopt: taking over the lock of layoutopt optimize (pid {pid} on {HOST}), which is "
        f"no longer running ({tmp_path / LOCK})\n"
    )


def test_a_lock_of_another_host_cannot_be_checked_and_is_refused(tmp_path):
    write_lock(tmp_path, dead_pid(), host="elsewhere.example")
    with pytest.raises(FolderBusy, match=r"in use by layoutopt optimize \(pid \d+ on elsewhere"):
        FolderLock(tmp_path, "optimize").acquire()
    assert json.loads((tmp_path / LOCK).read_text())["host"] == "elsewhere.example"


def test_an_unreadable_lock_is_taken_over(tmp_path, capsys):
    (tmp_path / LOCK).write_text('{"pid": 12')  # its writer died while filling it
    with FolderLock(tmp_path, "optimize") as lock:
        assert lock.held
    assert "taking over an unreadable lock, which is no longer running" in capsys.readouterr().err


def test_shrunk_cap_names_the_lowered_cap():
    assert shrunk_cap({"iterations": 20}, {"iterations": 30}) is None
    assert shrunk_cap(
        {"iterations": 20, "refine_iterations": 60}, {"iterations": 20, "refine_iterations": 5}
    ) == (
        "the checkpoint has refine_iterations=60, this run refine_iterations=5 "
        "(an iteration cap may only grow)"
    )


# ------------------------------------------------------------------ the command line
@pytest.fixture(scope="module")
def inputs(tmp_path_factory):
    d = tmp_path_factory.mktemp("lock_inputs")
    write_cube_on_sphere(d)
    return d


def optimize(inputs: Path, out: Path, *extra) -> list[str]:
    return [
        "optimize", "--mesh", inputs / "sphere.obj", "--layout", inputs / "cube.obj",
        "--out", out, "--quiet", "--no-pictures", "--w-align", "0", *extra,
    ]  # fmt: skip


def test_a_second_run_into_a_busy_folder_refuses_and_the_first_completes(inputs, tmp_path, capsys):
    out, go = tmp_path / "run", tmp_path / "go"
    args = [str(a) for a in optimize(inputs, out, "--iterations", "40")]
    # the first run waits at iteration 12 (past its first checkpoint) until the test says go
    code = (
        "import sys, time\n"
        "from pathlib import Path\n"
        "from layoutopt.optimize.optimizer import Optimizer\n"
        "real = Optimizer.step\n"
        "def step(self):\n"
        "    while self.schedule.iteration == 12 and not Path(sys.argv[1]).exists():\n"
        "        time.sleep(0.01)\n"
        "    return real(self)\n"
        "Optimizer.step = step\n"
        "from layoutopt.cli import main\n"
        "sys.exit(main(sys.argv[2:]))\n"
    )
    env = {**os.environ, "PYTHONPATH": str(REPO), "OMP_NUM_THREADS": "1"}
    first = subprocess.Popen([sys.executable, "-c", code, str(go), *args], env=env)
    while not (out / CHECKPOINT).exists() and first.poll() is None:
        time.sleep(0.005)
    busy = (
        f"layoutopt: error: {out}: in use by layoutopt optimize (pid {first.pid} on {HOST}) "
        f"(lock {out / LOCK}; remove it if that run is gone)\n"
    )
    # a new run and a resume alike: neither touches the folder
    assert cli(capsys, *optimize(inputs, out, "--iterations", "20")) == (2, busy)
    assert cli(capsys, *optimize(inputs, out, "--iterations", "40", "--resume")) == (2, busy)
    go.touch()
    assert first.wait(timeout=300) == 0
    status = json.loads((out / STATUS).read_text())
    assert (status["state"], status["iteration"]) == ("complete", read_checkpoint(out)["iteration"])
    assert not (out / LOCK).exists()


def test_a_stale_lock_in_the_folder_is_taken_over_by_optimize(inputs, tmp_path, capsys):
    out = tmp_path / "run"
    out.mkdir()
    pid = dead_pid()
    write_lock(out, pid)
    assert cli(capsys, *optimize(inputs, out, "--iterations", "3"))[0] == 0
    assert json.loads((out / STATUS).read_text())["state"] == "complete"
    assert not (out / LOCK).exists()


def test_a_refused_run_leaves_the_folder_as_it_was(inputs, tmp_path, capsys):
    out = tmp_path / "run"
    assert cli(capsys, *optimize(inputs, out, "--iterations", "3"))[0] == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    bad = tmp_path / "bad.obj"
    bad.write_text("v 0 0 0\n")
    code, err = cli(
        capsys, "optimize", "--mesh", inputs / "sphere.obj", "--layout", bad, "--out", out,
        "--quiet", "--no-pictures",
    )  # fmt: skip
    assert code == 2 and err.count("\n") == 1
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    # nor does a new folder survive a run refused on its input
    code, _ = cli(
        capsys, "optimize", "--mesh", inputs / "sphere.obj", "--layout", bad,
        "--out", tmp_path / "new" / "run", "--quiet",
    )  # fmt: skip
    assert code == 2 and not (tmp_path / "new").exists()


def test_resume_with_a_smaller_iteration_cap_is_refused(inputs, tmp_path, capsys):
    out = tmp_path / "run"
    assert cli(capsys, *optimize(inputs, out, "--iterations", "20"))[0] == 0
    code, err = cli(capsys, *optimize(inputs, out, "--iterations", "10", "--resume"))
    ck = out / CHECKPOINT
    assert (code, err) == (
        2,
        f"layoutopt: error: {ck}: the checkpoint has iterations=20, this run iterations=10 (an "
        f"iteration cap may only grow); delete {ck} or run without --resume to start over\n",
    )
    assert read_checkpoint(out)["iteration"] == 20
    assert json.loads((out / STATUS).read_text())["state"] == "complete"


def test_an_interruption_while_the_lock_is_filled_leaves_no_lock(tmp_path, monkeypatch):
    import layoutopt.lock as lock_module

    def interrupted(fd, *args, **kwargs):
        os.close(fd)
        raise KeyboardInterrupt

    monkeypatch.setattr(lock_module.os, "fdopen", interrupted)
    with pytest.raises(KeyboardInterrupt):
        FolderLock(tmp_path, "correspond").acquire()
    assert list(tmp_path.iterdir()) == []
