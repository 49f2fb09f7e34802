"""The command line's failure modes (issue 10): each bad input or interruption ends in one line
on stderr and a known exit status, never a traceback, a hang or a silently wrong result.

One test (or parametrized group) per row of the issue's table, in its order; each asserts the
exact exit status and message.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from cli_helpers import cli, write_cube_on_sphere

import layoutopt.optimize.run as run_module
from layoutopt.cli import main
from layoutopt.errors import EmbeddingError
from layoutopt.files import atomic_write_bytes
from layoutopt.interrupt import interruption
from layoutopt.io import write_mesh
from layoutopt.layout.cage import save_cage
from layoutopt.layout.init.procedural import cube_cage
from layoutopt.optimize.checkpoint import CHECKPOINT, read_checkpoint
from layoutopt.optimize.run import MAX_PERTURB, RESULT_FILES, STATUS, optimize_run
from layoutopt.surface import shapes

REPO = Path(__file__).resolve().parents[1]
HINT = "delete {} or run without --resume to start over"


def usage_error(command: str, message: str) -> str:
    return f"layoutopt {command}: error: {message} (see layoutopt {command} --help)\n"


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("failures")
    V, _ = write_cube_on_sphere(d)
    save_cage(d / "cube2.obj", *cube_cage(k=2, samples_per_arc=1, fit_to=V))
    return d


def mesh_layout(files, layout="cube.obj"):
    return ["--mesh", files / "sphere.obj", "--layout", files / layout]


def optimize(files, out, *extra, layout="cube.obj"):
    return ["optimize", *mesh_layout(files, layout), "--out", out, "--quiet", *extra]


@pytest.fixture(scope="module")
def done(files, tmp_path_factory):
    """The folder of a finished 6-iteration run (no pictures)."""
    out = tmp_path_factory.mktemp("done") / "run"
    assert main([str(a) for a in optimize(files, out, "--iterations", 6, "--no-pictures")]) == 0
    return out


@pytest.fixture
def folder(done, tmp_path):
    """A private copy of :func:`done`."""
    return Path(shutil.copytree(done, tmp_path / "run"))


def strip_times(history: list[dict]) -> list[dict]:
    return [{k: v for k, v in r.items() if k != "seconds"} for r in history]


# ---- row: --resume with a checkpoint of another layout / another run, or a missing --layout
@pytest.mark.parametrize(
    "extra, layout, differs",
    [
        ((), "cube2.obj", "--layout cube2.obj differs from the layout the checkpoint was made from (cube.obj)"),
        (("--threads", 2), "cube.obj", "the checkpoint has threads=1, this run threads=2"),
        (("--perturb", 0.01), "cube.obj", "the checkpoint has perturb=0.0, this run perturb=0.01"),
        (("--seed", 4), "cube.obj", "the checkpoint has seed=0, this run seed=4"),
        (("--sample-spacing", 0.05), "cube.obj", "the checkpoint has sample_spacing=None, this run sample_spacing=0.05"),
        (("--w-align", 0), "cube.obj", "the checkpoint has weights.w_align=0.1, this run weights.w_align=0.0"),
    ],
    ids=["layout", "threads", "perturb", "seed", "sample-spacing", "w-align"],
)  # fmt: skip
def test_resume_of_another_run_is_refused_naming_the_difference(
    files, folder, capsys, extra, layout, differs
):
    ck = folder / CHECKPOINT
    before = ck.read_bytes()
    code, err = cli(capsys, *optimize(files, folder, "--resume", *extra, layout=layout))
    assert code == 2
    assert err == f"layoutopt: error: {ck}: {differs}; {HINT.format(ck)}\n"
    assert ck.read_bytes() == before  # nothing was touched


def test_restart_other_starts_over_where_resume_would_refuse(files, folder, capsys):
    # what the pipeline passes: a checkpoint of another run (here: other --w-align) is replaced
    ck = folder / CHECKPOINT
    args = optimize(files, folder, "--resume", "--restart-other", "--w-align", 0, "--iterations", 3)
    code, err = cli(capsys, *args, "--no-pictures")
    assert code == 0 and err.startswith(f"layoutopt: not resuming ({ck}: the checkpoint has")
    assert err.rstrip().endswith("starting a new run") and err.count("\n") == 1
    history = json.loads((folder / "history.json").read_text())
    assert history["header"]["config"]["weights"]["w_align"] == 0.0
    assert len(history["records"]) == 3


def test_resume_with_a_changed_mesh_file_is_refused(files, folder, tmp_path, capsys):
    V, F = shapes.icosphere(2, radius=2.01)
    write_mesh(tmp_path / "sphere.obj", V, F)  # same name, other content
    ck = folder / CHECKPOINT
    args = ["--layout", files / "cube.obj", "--out", folder, "--quiet", "--resume"]
    code, err = cli(capsys, "optimize", "--mesh", tmp_path / "sphere.obj", *args)
    assert code == 2
    assert err == (
        f"layoutopt: error: {ck}: --mesh sphere.obj differs from the mesh the checkpoint was "
        f"made from (sphere.obj); {HINT.format(ck)}\n"
    )


def test_resume_with_a_missing_layout_file_is_refused(files, folder, capsys):
    code, err = cli(capsys, *optimize(files, folder, "--resume", layout="missing.obj"))
    assert (
        code == 2 and err == f"layoutopt: error: {files / 'missing.obj'}: layout file not found\n"
    )


def test_resume_may_raise_the_iteration_cap_and_continues_the_same_run(files, folder, tmp_path):
    """The one option a resumed run may change; the result is the uninterrupted 9-iteration run."""
    assert main([str(a) for a in optimize(files, folder, "--iterations", 9, "--resume")]) == 0
    ref = tmp_path / "ref"
    assert main([str(a) for a in optimize(files, ref, "--iterations", 9, "--no-pictures")]) == 0
    assert (folder / "optimized.json").read_bytes() == (ref / "optimized.json").read_bytes()
    got = json.loads((folder / "history.json").read_text())["records"]
    want = json.loads((ref / "history.json").read_text())["records"]
    assert strip_times(got) == strip_times(want) and len(got) == 9


def test_resume_without_a_checkpoint_starts_a_new_run_with_a_notice(files, tmp_path, capsys):
    out = tmp_path / "fresh"
    code, err = cli(capsys, *optimize(files, out, "--iterations", 2, "--no-pictures", "--resume"))
    assert code == 0 and err == f"layoutopt: no checkpoint in {out}; starting a new run\n"
    assert read_checkpoint(out)["iteration"] == 2


# ---- row: a checkpoint written as two files, one after the other
def test_the_checkpoint_is_one_file(done):
    assert sorted(p.name for p in done.glob("checkpoint*")) == [CHECKPOINT]


def test_a_kill_inside_the_checkpoint_write_resumes_exactly(files, folder, tmp_path):
    """What a kill during the write leaves (the previous checkpoint and a half-written temporary
    file beside it) resumes to the uninterrupted run; ``tests/test_checkpoint.py`` kills at every
    point of every write."""
    newer = (folder / CHECKPOINT).read_bytes()
    (folder / f".{CHECKPOINT}.x1.tmp").write_bytes(newer[: len(newer) // 2])
    assert main([str(a) for a in optimize(files, folder, "--iterations", 9, "--resume")]) == 0
    ref = tmp_path / "ref"
    assert main([str(a) for a in optimize(files, ref, "--iterations", 9, "--no-pictures")]) == 0
    assert (folder / "optimized.json").read_bytes() == (ref / "optimized.json").read_bytes()
    assert not list(folder.glob(".*.tmp"))


def test_a_two_file_checkpoint_of_an_older_version_is_refused(files, tmp_path, capsys):
    out = tmp_path / "old"
    out.mkdir()
    (out / "checkpoint_embedding.json").write_text("{}")
    (out / "checkpoint_state.json").write_text("{}")
    code, err = cli(capsys, *optimize(files, out, "--resume"))
    assert code == 2
    assert err == (
        f"layoutopt: error: {out / 'checkpoint_state.json'}: checkpoint of an older layoutopt, "
        "which cannot be checked; run without --resume to start over\n"
    )
    # a new run in the folder removes the old pair
    assert main([str(a) for a in optimize(files, out, "--iterations", 1, "--no-pictures")]) == 0
    assert not (out / "checkpoint_state.json").exists()


# ---- row: checkpoint truncated, empty, binary, or missing a key, then --resume
def _drop_key(path: Path) -> None:
    data = json.loads(path.read_text())
    del data["state"]["schedule"]
    path.write_text(json.dumps(data))


@pytest.mark.parametrize(
    "damage, message",
    [
        (lambda p: p.write_bytes(p.read_bytes()[:1000]), "checkpoint file is not valid JSON (JSONDecodeError: "),
        (lambda p: p.write_bytes(b""), "checkpoint file is not valid JSON (JSONDecodeError: Expecting value: line 1 column 1 (char 0))"),
        (lambda p: p.write_bytes(b"\x89PNG\r\n\x1a\n\xff\xfe\x00"), "checkpoint file is not valid JSON (UnicodeDecodeError: "),
        (_drop_key, "checkpoint has no 'schedule' entry"),
    ],
    ids=["truncated", "empty", "binary", "missing-key"],
)  # fmt: skip
def test_a_damaged_checkpoint_is_one_line_that_says_how_to_start_over(
    files, folder, capsys, damage, message
):
    ck = folder / CHECKPOINT
    damage(ck)
    code, err = cli(capsys, *optimize(files, folder, "--resume"))
    assert code == 2 and err.count("\n") == 1
    assert err.startswith(f"layoutopt: error: {ck}: {message}")
    assert err.endswith(f"; {HINT.format(ck)}\n")


def test_after_a_damaged_checkpoint_a_run_without_resume_starts_over(files, folder, capsys):
    (folder / CHECKPOINT).write_bytes(b"")
    code, _ = cli(capsys, *optimize(files, folder, "--iterations", 2, "--no-pictures"))
    assert code == 0 and read_checkpoint(folder)["iteration"] == 2


# ---- row: --perturb 1e3 (or larger)
@pytest.mark.parametrize("value", ["1e3", "1e300", "1.5"])
def test_perturb_beyond_its_bound_is_refused(files, tmp_path, capsys, value):
    code, err = cli(capsys, *optimize(files, tmp_path / "r", "--perturb", value))
    assert code == 2
    assert err == usage_error("optimize", f"argument --perturb: must be <= 1.0, got {value}")
    assert not (tmp_path / "r").exists()


def test_perturb_at_its_bound_ends_promptly_in_one_line(files, tmp_path, capsys):
    """At the bound (a move of up to the unit-area surface's size) the cube's arcs tangle: the
    run refuses the initial embedding at once, where 1e3 used to hang past 300 s."""
    start = time.perf_counter()
    code, err = cli(capsys, *optimize(files, tmp_path / "r", "--perturb", 1, "--seed", 3))
    assert code == 2 and err.count("\n") == 1
    assert err.startswith("layoutopt: error: initial embedding is invalid: arcs cross: ")
    assert time.perf_counter() - start < 120  # a hang guard, not a timing measurement
    assert not (tmp_path / "r").exists()


def test_library_refuses_an_unbounded_perturb(files, tmp_path):
    assert MAX_PERTURB == 1.0  # the command line's bound (layoutopt/cli/optimize.py) agrees
    with pytest.raises(
        EmbeddingError, match=r"perturb must be in \[0, 1.0\] \(unit-area units\), got 1000.0"
    ):
        optimize_run(files / "sphere.obj", files / "cube.obj", tmp_path / "r", perturb=1e3)


# ---- row: a malformed cage OBJ
CAGE_HEAD = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\n"


@pytest.mark.parametrize(
    "text, reason",
    [
        ("v 0 0 0\nv 1 2\nv 0 1 0\nf 1 2 3\n", "2: a vertex needs three finite coordinates"),
        ("v 0 0 nan\nv 1 0 0\nv 0 1 0\nf 1 2 3\n", "1: a vertex needs three finite coordinates"),
        ("v 0 0 x\n", "1: vertex coordinates are not numbers"),
        (CAGE_HEAD + "f 0 1 2\n", "5: face index 0 (OBJ indices start at 1)"),
        (CAGE_HEAD + "f 1 2 3\nf 1 2 9\n", "6: face index out of range (the file has 4 vertices)"),
        (CAGE_HEAD + "f 1 2 -7\n", "5: face index out of range (the file has 4 vertices)"),
        (CAGE_HEAD + "f 1 2\n", "5: a face needs at least 3 vertices, got 2"),
        (CAGE_HEAD + "f 1 2 a\n", "5: face indices are not integers"),
        (CAGE_HEAD, ": a layout needs vertices and faces"),
        (b"\x00\xff\xfe binary \x80\x81", ": not a text OBJ file (binary content)"),
    ],
    ids=["short-v", "nan-v", "text-v", "index-0", "index-high", "index-negative", "two-vertex-face",
         "text-index", "no-faces", "binary"],
)  # fmt: skip
def test_a_malformed_cage_is_reported_with_file_and_line(files, tmp_path, capsys, text, reason):
    cage = tmp_path / "cage.obj"
    cage.write_bytes(text if isinstance(text, bytes) else text.encode())
    code, err = cli(capsys, "check", "--mesh", files / "sphere.obj", "--layout", cage)
    sep = "" if reason.startswith(":") else ":"
    assert code == 2 and err == f"layoutopt: error: {cage}{sep}{reason}\n"


# ---- rows: --iterations 0 or negative; --sample-spacing 0 or nan; -0.1, --w-align -1 or nan
# (and every other numeric option: range and finiteness at the boundary, argparse's exit 2)
@pytest.mark.parametrize(
    "command, option, value, message",
    [
        ("optimize", "--iterations", "0", "must be >= 1, got 0"),
        ("optimize", "--iterations", "-3", "must be >= 1, got -3"),
        ("optimize", "--iterations", "2.5", "not an integer: '2.5'"),
        ("optimize", "--sample-spacing", "0", "must be >= 0.001, got 0"),
        ("optimize", "--sample-spacing", "nan", "must be finite, got 'nan'"),
        ("optimize", "--sample-spacing", "-0.1", "must be >= 0.001, got -0.1"),
        ("optimize", "--sample-spacing", "1e-320", "must be >= 0.001, got 1e-320"),
        ("optimize", "--sample-spacing", "5", "must be <= 1.0, got 5"),
        ("optimize", "--w-align", "-1", "must be >= 0.0, got -1"),
        ("optimize", "--w-align", "nan", "must be finite, got 'nan'"),
        ("optimize", "--w-align", "inf", "must be finite, got 'inf'"),
        ("optimize", "--w-align", "1e308", "must be <= 1000.0, got 1e308"),
        ("optimize", "--seed", "-1", "must be >= 0, got -1"),
        ("optimize", "--perturb", "-0.1", "must be >= 0, got -0.1"),
        ("optimize", "--threads", "0", "must be >= 1, got 0"),
        ("optimize", "--threads", "100000", "must be <= 1024, got 100000"),
        ("check", "--w-align", "-1", "must be >= 0.0, got -1"),
        ("check", "--threads", "x", "not an integer: 'x'"),
        ("render", "--threads", "-2", "must be >= 1, got -2"),
        ("layout", "--patches", "0", "must be >= 1, got 0"),
        ("layout", "--patches", "1e9", "not an integer: '1e9'"),
        ("layout", "--patches", "1000000", "must be <= 100000, got 1000000"),
        ("layout", "--k", "0", "must be >= 1, got 0"),
        ("layout", "--k", "1000", "must be <= 100, got 1000"),
        ("layout", "--perturb", "1e3", "must be <= 1.0, got 1e3"),
        ("layout", "--perturb", "nan", "must be finite, got 'nan'"),
        ("layout", "--seed", "-5", "must be >= 0, got -5"),
    ],
)
def test_numeric_options_are_checked_at_the_boundary(
    files, tmp_path, capsys, command, option, value, message
):
    out = tmp_path / "out"
    base = {
        "optimize": optimize(files, out),
        "check": ["check", *mesh_layout(files)],
        "render": ["render", *mesh_layout(files), "--out", out / "p.png"],
        "layout": ["layout", "--mesh", files / "sphere.obj", "--out", out / "c.obj"],
    }[command]
    code, err = cli(capsys, *base, f"{option}={value}")
    assert code == 2 and err == usage_error(command, f"argument {option}: {message}")
    assert not out.exists()


# ---- row: every output file has the permissions the umask gives
@pytest.mark.parametrize("umask", [0o022, 0o027, 0o077])
def test_outputs_get_the_umask_permissions(files, tmp_path, capsys, umask):
    old = os.umask(umask)
    try:
        out = tmp_path / "run"
        assert cli(capsys, *optimize(files, out, "--iterations", 2))[0] == 0
        assert cli(capsys, "render", *mesh_layout(files), "--out", tmp_path / "p.jpg")[0] == 0
        args = ["--mesh", files / "sphere.obj", "--method", "cube", "--out", tmp_path / "c.obj"]
        assert cli(capsys, "layout", *args)[0] == 0
    finally:
        os.umask(old)
    written = [*out.iterdir(), tmp_path / "p.jpg", tmp_path / "c.obj"]
    assert {"before.png", "after.png", CHECKPOINT} <= {p.name for p in written}
    for p in written:
        assert p.stat().st_mode & 0o777 == 0o666 & ~umask, p.name


# ---- row: a reused --out with other options
def test_a_new_run_in_a_used_folder_leaves_none_of_the_old_files(files, tmp_path, capsys):
    out = tmp_path / "run"
    assert cli(capsys, *optimize(files, out, "--iterations", 2))[0] == 0
    assert {"before.png", "after.png", "direction_field.json"} <= {p.name for p in out.iterdir()}
    (out / "notes.txt").write_text("mine")  # not a result file: left alone
    assert (
        cli(capsys, *optimize(files, out, "--iterations", 2, "--w-align", 0, "--no-pictures"))[0]
        == 0
    )
    status = json.loads((out / STATUS).read_text())
    assert status["state"] == "complete"
    assert sorted(p.name for p in out.iterdir()) == sorted([*status["files"], "notes.txt"])
    assert set(status["files"]) == {
        "initial.json", "initial.obj", CHECKPOINT, "optimized.json", "optimized.obj",
        "overlay.obj", "history.json", STATUS,
    }  # fmt: skip


def test_a_resume_without_pictures_drops_the_stale_after_picture(files, tmp_path, capsys):
    out = tmp_path / "run"
    assert cli(capsys, *optimize(files, out, "--iterations", 2, "--w-align", 0))[0] == 0
    args = optimize(files, out, "--iterations", 3, "--w-align", 0, "--no-pictures", "--resume")
    assert cli(capsys, *args)[0] == 0
    names = {p.name for p in out.iterdir()}
    assert (
        "before.png" in names and "after.png" not in names
    )  # the start is this run's; the end moved
    assert sorted(names) == json.loads((out / STATUS).read_text())["files"]


# ---- row: a failed optimize
def test_a_failed_optimize_leaves_no_folder(files, tmp_path, capsys):
    # scrambled corners are repaired now (Appendix C); a start tangled by --perturb is not
    out = tmp_path / "a" / "b" / "run"
    code, err = cli(capsys, *optimize(files, out, "--perturb", 1, "--seed", 3))
    assert code == 2 and err.startswith("layoutopt: error: initial embedding is invalid: ")
    assert not (tmp_path / "a").exists()


def test_a_failed_optimize_leaves_an_earlier_run_as_it_was(files, folder, capsys):
    # the failure comes after the field's phase rewrote status.json (issue 25): it is put back
    before = {p.name: p.read_bytes() for p in folder.iterdir()}
    code, err = cli(capsys, *optimize(files, folder, "--perturb", 1, "--seed", 3))
    assert code == 2 and err.startswith("layoutopt: error: initial embedding is invalid: ")
    assert {p.name: p.read_bytes() for p in folder.iterdir()} == before


def test_a_write_failure_after_the_start_removes_the_folder_it_created(
    files, tmp_path, capsys, monkeypatch
):
    def full_disk(*args):
        raise OSError(28, "cannot write initial.json: No space left on device")

    monkeypatch.setattr(run_module, "write_results", full_disk)
    out = tmp_path / "new" / "run"
    code, err = cli(capsys, *optimize(files, out, "--no-pictures"))
    assert code == 2
    assert (
        err == "layoutopt: error: [Errno 28] cannot write initial.json: No space left on device\n"
    )
    assert not (tmp_path / "new").exists()
    # a folder that was there before is kept, marked failed
    out.mkdir(parents=True)
    assert cli(capsys, *optimize(files, out, "--no-pictures"))[0] == 2
    status = json.loads((out / STATUS).read_text())
    assert status["state"] == "failed" and "No space left" in status["error"]


# ---- row: write errors name the target, not the temporary file
def test_write_errors_name_the_target(files, tmp_path, capsys):
    target = tmp_path / "cage.obj"
    target.mkdir()  # a folder where the file should go
    args = ["--mesh", files / "sphere.obj", "--method", "cube", "--out", target]
    code, err = cli(capsys, "layout", *args)
    assert (
        code == 2 and err == f"layoutopt: error: [Errno 21] cannot write {target}: Is a directory\n"
    )
    assert [p.name for p in target.parent.iterdir()] == ["cage.obj"]  # no temporary left
    blocker = tmp_path / "file"
    blocker.write_text("")
    for out, errno, reason in (
        (blocker, 17, "File exists"),
        (blocker / "run", 20, "Not a directory"),
    ):
        code, err = cli(capsys, *optimize(files, out, "--iterations", 1))
        assert code == 2
        assert err == f"layoutopt: error: [Errno {errno}] cannot create folder {out}: {reason}\n"
    with pytest.raises(OSError, match=re.escape(f"cannot write {blocker / 'x.json'}: ")):
        atomic_write_bytes(blocker / "x.json", b"{}")


# ---- row: Ctrl-C
def test_numba_wrapped_ctrl_c_counts_as_an_interrupt():
    # numba's dispatcher turns a KeyboardInterrupt raised inside a kernel's call back into
    # Python into SystemError("... returned a result with an exception set") from it
    def wrapped(inner: BaseException) -> SystemError:
        try:
            try:
                raise inner
            except BaseException as exc:
                raise SystemError("returned a result with an exception set") from exc
        except SystemError as outer:
            return outer

    stop = KeyboardInterrupt()
    assert interruption(stop) is stop and interruption(wrapped(stop)) is stop
    assert interruption(wrapped(ValueError("a kernel's own error"))) is None
    assert interruption(ValueError("x")) is None


@pytest.mark.slow
def test_ctrl_c_is_one_line_exit_130_and_keeps_the_checkpoint(files, tmp_path):
    out = tmp_path / "run"
    args = optimize(files, out, "--iterations", 200, "--no-pictures", "--w-align", 0)
    proc = subprocess.Popen(
        [sys.executable, "-m", "layoutopt.cli", *map(str, args)],
        env={**os.environ, "PYTHONPATH": str(REPO), "OMP_NUM_THREADS": "1"},
        stderr=subprocess.PIPE,
        text=True,
        # a child of a non-interactive shell may inherit SIGINT ignored: restore Python's
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.default_int_handler),
    )
    while not (out / CHECKPOINT).exists() and proc.poll() is None:
        time.sleep(0.005)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130
    m = re.fullmatch(
        r"layoutopt: interrupted at iteration (\d+); resume with --resume \(from iteration (\d+)\)\n",
        err,
    )
    assert m, err
    k, j = int(m[1]), int(m[2])
    assert j <= k and read_checkpoint(out)["iteration"] == j  # the last checkpoint is intact
    status = json.loads((out / STATUS).read_text())
    assert (status["state"], status["iteration"], status["checkpoint"]) == ("interrupted", k, j)
    assert main([str(a) for a in [*args, "--resume"]]) == 0
    assert json.loads((out / STATUS).read_text())["state"] == "complete"


def test_ctrl_c_before_the_run_starts_is_one_line(files, tmp_path, capsys, monkeypatch):
    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(run_module, "load_mesh", interrupted)
    code, err = cli(capsys, *optimize(files, tmp_path / "run"))
    assert code == 130 and err == "layoutopt: interrupted\n"
    assert not (tmp_path / "run").exists()


# ---- row: render --out picture.jpg
def test_render_writes_the_format_its_suffix_names(files, tmp_path, capsys):
    for name, magic in (
        ("p.jpg", b"\xff\xd8\xff"),
        ("p.png", b"\x89PNG\r\n\x1a\n"),
        ("p.tif", b"II*\x00"),
    ):
        code, err = cli(capsys, "render", *mesh_layout(files), "--out", tmp_path / name)
        assert code == 0 and err == ""
        assert (tmp_path / name).read_bytes().startswith(magic), name


@pytest.mark.parametrize("name", ["picture.xyz", "picture", "picture.pdf"])
def test_render_refuses_an_unknown_picture_format(files, tmp_path, capsys, name):
    out = tmp_path / name
    code, err = cli(capsys, "render", *mesh_layout(files), "--out", out)
    suffix = out.suffix or "(no suffix)"
    assert code == 2 and err == (
        f"layoutopt: error: {out}: unknown picture format {suffix!r}; "
        "use .png, .jpg, .tif, .bmp or .webp\n"
    )
    assert not out.exists()


# ---- row: a quad-faced mesh passed as the surface
QUAD_V = np.array(
    [[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0, 0, 1], [1, 0, 1], [1, 1, 1], [0, 1, 1]]
)
QUADS = [[0, 3, 2, 1], [4, 5, 6, 7], [0, 1, 5, 4], [1, 2, 6, 5], [2, 3, 7, 6], [3, 0, 4, 7]]


def quad_cube(path: Path) -> None:
    v = "".join(f"{x} {y} {z}\n" for x, y, z in QUAD_V)
    faces = "".join(f"4 {' '.join(map(str, q))}\n" for q in QUADS)
    if path.suffix == ".obj":
        path.write_text(
            "".join(f"v {line}" for line in v.splitlines(True))
            + "".join("f " + " ".join(str(i + 1) for i in q) + "\n" for q in QUADS)
        )
    elif path.suffix == ".off":
        path.write_text(f"OFF\n8 6 0\n{v}{faces}")
    else:
        path.write_text(
            "ply\nformat ascii 1.0\nelement vertex 8\nproperty float x\nproperty float y\n"
            "property float z\nelement face 6\nproperty list uchar int vertex_indices\n"
            f"end_header\n{v}{faces}"
        )  # fmt: skip


@pytest.mark.parametrize(
    "suffix, message",
    [
        (".obj", ":9: a face with 4 vertices; a triangle mesh has at most 3 (triangulate it first)"),
        (".off", ": faces with more than 3 vertices (6 faces make 12 triangles); a triangle mesh is needed (triangulate it first)"),
        (".ply", ": faces with more than 3 vertices (6 faces make 12 triangles); a triangle mesh is needed (triangulate it first)"),
    ],
)  # fmt: skip
def test_a_quad_mesh_is_refused_not_triangulated(files, tmp_path, capsys, suffix, message):
    mesh = tmp_path / f"quads{suffix}"
    quad_cube(mesh)
    code, err = cli(capsys, "check", "--mesh", mesh, "--layout", files / "cube.obj")
    assert code == 2 and err == f"layoutopt: error: {mesh}{message}\n"


# ---- row: layoutopt.energy.embedding_distortion with a mesh (or layout) that is not the embedding's
def test_distortion_refuses_arguments_that_do_not_belong_together(sphere_cube):
    from layoutopt.energy import embedding_distortion
    from layoutopt.surface.mesh import TriMesh

    layout, emb = sphere_cube
    twin = TriMesh(emb.mesh.V, emb.mesh.F)  # equal arrays, another mesh object
    with pytest.raises(EmbeddingError, match=r"^the mesh is not the embedding's mesh$"):
        embedding_distortion(twin, layout, emb)
    with pytest.raises(EmbeddingError, match=r"^the layout is not the embedding's layout$"):
        embedding_distortion(emb.mesh, emb.layout.__class__.from_dict(layout.to_dict()), emb)


def test_every_result_file_name_is_known(done):
    """The stale-file cleanup knows every name a run writes."""
    assert {p.name for p in done.iterdir()} <= set(RESULT_FILES)
