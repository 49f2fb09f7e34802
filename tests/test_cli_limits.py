"""The size-estimate guard (issue 24, class 1): a request whose memory estimate exceeds the
limit (``--max-memory``, by default the memory available) is refused in one line naming both,
before any work and before any output exists; options that cannot work are refused up front."""

from __future__ import annotations

import re
import subprocess
import sys

import pytest
from cli_helpers import cli, write_sphere_pair

from layoutopt.io import write_mesh
from layoutopt.limits import available_memory, check_memory, format_size, parse_size
from layoutopt.surface import shapes

ERROR = "layoutopt: error: "


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("limits")
    write_sphere_pair(d)
    write_mesh(d / "ico.obj", *shapes.icosphere(0))
    return d


def quads(files, out, *size):
    return ("quads", "--mesh", files / "sphere.obj", "--embedding", files / "cube.obj", "--out",
            out, "--quiet", *size)  # fmt: skip


@pytest.mark.parametrize(
    "text, size", [("512M", 512 << 20), ("4G", 4 << 30), ("1.5GB", 3 << 29), ("1000", 1000)]
)
def test_sizes_parse_in_binary_units(text, size):
    assert parse_size(text) == size


@pytest.mark.parametrize("text", ["", "lots", "-1G", "0", "4Q"])
def test_bad_sizes_are_refused(text):
    with pytest.raises(ValueError):
        parse_size(text)


def test_sizes_format_in_the_largest_unit():
    assert format_size(1000) == "1000 B"
    assert format_size(3 << 29) == "1.5 GB"
    assert format_size(10**15) == "909.5 TB"
    assert format_size(10**22) == "9.1e+09 TB"


def test_available_memory_is_the_kernels_figure():
    with open("/proc/meminfo") as fh:
        kb = next(int(line.split()[1]) for line in fh if line.startswith("MemAvailable:"))
    # the figure moves while other processes run: within 10% of a second reading
    assert abs(available_memory() - kb * 1024) < 0.1 * kb * 1024


def test_a_python_integer_of_any_size_is_compared_without_overflow():
    with pytest.raises(Exception, match=r"^x needs about 9\.1e\+10 TB of memory, over the limit"):
        check_memory("x", 10**20 * 1000)


@pytest.mark.parametrize(
    "size, message",
    [
        (("--quads", "1000000000"), "--quads 1000000000 needs about 931.3 GB of memory, over the "
         "limit of 1.0 GB (--max-memory)"),
        (("--edge-length", "1e-6"), r"--edge-length 1e-06 (about 1e+12 quads) needs about 909.5 "
         "TB of memory, over the limit of 1.0 GB (--max-memory)"),
        (("--quads", "12345678901234567890"), "--quads 12345678901234567890 needs about 1.1e+10 "
         "TB of memory, over the limit of 1.0 GB (--max-memory)"),
    ],
)  # fmt: skip
def test_quads_beyond_the_limit_are_refused_before_any_work(files, tmp_path, capsys, size, message):
    out = tmp_path / "q.obj"
    code, err = cli(capsys, *quads(files, out, *size, "--max-memory", "1G"))
    assert (code, err) == (2, ERROR + message + "\n")
    assert list(tmp_path.iterdir()) == []


def test_the_default_limit_is_the_memory_available(files, tmp_path, capsys):
    code, err = cli(capsys, *quads(files, tmp_path / "q.obj", "--quads", "9" * 20))
    assert code == 2
    assert re.fullmatch(
        ERROR + r"--quads 9{20} needs about 9\.1e\+10 TB of memory, over the limit of [0-9.]+ "
        r"[kMGT]?B \(the memory available; see --max-memory\)\n",
        err,
    ), err


@pytest.mark.slow
def test_the_exact_count_is_checked_after_the_chord_sizes(files, tmp_path, capsys):
    # --quads 1910 (1.91 MB) passes the 1,925,120-byte limit; the cube's chord integers give
    # 6 x 18^2 = 1,944 quads (1.94 MB), the count closest to 1,910, refused before extraction
    code, err = cli(capsys, *quads(files, tmp_path / "q.obj", "--quads", "1910",
                                   "--max-memory", "1880k"))  # fmt: skip
    assert (code, err) == (
        2,
        ERROR + "1944 quads needs about 1.9 MB of memory, over the limit of 1.8 MB "
        "(--max-memory)\n",
    )
    assert list(tmp_path.iterdir()) == []


def test_quadriflow_beyond_the_limit_is_refused(files, tmp_path, capsys):
    out = tmp_path / "qf.obj"
    code, err = cli(capsys, "baseline", "quadriflow", "--mesh", files / "sphere.obj", "--out", out,
                    "--quads", "1000000", "--max-memory", "8G")  # fmt: skip
    assert (code, err) == (
        2,
        ERROR + "QuadriFlow at 1000000 quads needs about 59.6 GB of memory, over the limit of "
        "8.0 GB (--max-memory)\n",
    )
    assert list(tmp_path.iterdir()) == []


def correspond(files, out, *extra, mesh="sphere.obj"):
    return ("correspond", "--mesh-a", files / mesh, "--mesh-b", files / mesh,
            "--layout", files / "cube.obj", "--out", out, "--iterations", 0, "--no-picture",
            *extra)  # fmt: skip


def test_correspond_refuses_more_segments_than_faces_before_any_work(files, tmp_path, capsys):
    code, err = cli(capsys, *correspond(files, tmp_path / "run", "--segments", 64, mesh="ico.obj"))
    assert (code, err) == (
        2,
        ERROR + "--segments 64: more clusters than surface A has faces (20)\n",
    )
    assert list(tmp_path.iterdir()) == []


def test_correspond_refuses_a_k_means_beyond_the_limit(files, tmp_path, capsys):
    code, err = cli(capsys, *correspond(files, tmp_path / "run", "--segments", 64,
                                        "--max-memory", "100k"))  # fmt: skip
    # 64 clusters x 320 faces x 24 bytes = 480 kB
    assert (code, err) == (
        2,
        ERROR + "--segments 64 over 320 faces needs about 480.0 kB of memory, over the limit of "
        "100.0 kB (--max-memory)\n",
    )
    assert list(tmp_path.iterdir()) == []


@pytest.mark.slow
def test_laplacian_smoothing_stops_once_converged(files, tmp_path, capsys):
    # the regular cube is a fixed point: 1000 rounds end after the first
    code = cli(capsys, "baseline", "laplacian", "--mesh", files / "sphere.obj", "--layout",
               files / "cube.obj", "--out", tmp_path / "lap", "--rounds", 1000)[0]  # fmt: skip
    assert code == 0
    report = (tmp_path / "lap" / "laplacian_report.json").read_text()
    assert '"rounds": 1,' in report and "converged (no corner moved more than 1e-12)" in report


def test_laplacian_rounds_are_bounded(files, tmp_path, capsys):
    # a smoothing that neither converges nor stops would run every round: the bound is a time one
    code, err = cli(capsys, "baseline", "laplacian", "--mesh", files / "sphere.obj", "--layout",
                    files / "cube.obj", "--out", tmp_path / "lap", "--rounds", 1001)  # fmt: skip
    assert (code, err) == (
        2,
        "layoutopt baseline laplacian: error: argument --rounds: must be <= 1000, got 1001 "
        "(see layoutopt baseline laplacian --help)\n",
    )
    assert not (tmp_path / "lap").exists()


@pytest.mark.parametrize("value", ["lots", "0", "-4G"])
def test_max_memory_must_be_a_size(files, tmp_path, capsys, value):
    code, err = cli(capsys, *quads(files, tmp_path / "q.obj", "--quads", 10, "--max-memory",
                                   value))  # fmt: skip
    assert code == 2 and err.count("\n") == 1
    assert err.startswith("layoutopt quads: error: argument --max-memory: ")


@pytest.mark.parametrize(
    "request_",
    [
        ("quads", "--quads", "1000000000"),
        ("quadriflow", "--quads", "100000000"),
        ("correspond", "--segments", "64"),
    ],
)
def test_a_refusal_loads_neither_torch_nor_numba(files, tmp_path, request_):
    """Refused "before any work" holds for the process too: the refusal comes before the
    seconds of torch and numba imports (the thread pinning sets only their environment)."""
    command, *size = request_
    if command == "quads":
        argv = quads(files, tmp_path / "q.obj", *size)
    elif command == "quadriflow":
        argv = ("baseline", "quadriflow", "--mesh", files / "sphere.obj",
                "--out", tmp_path / "qf.obj", *size)  # fmt: skip
    else:
        argv = correspond(files, tmp_path / "run", *size)
    script = (
        "import sys\n"
        "from layoutopt.cli import main\n"
        f"code = main({[str(a) for a in argv] + ['--max-memory', '1k']!r})\n"
        "print(code, 'torch' in sys.modules, 'numba' in sys.modules)\n"
    )
    run = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True)
    assert run.stdout.split() == ["2", "False", "False"], run.stderr
    assert "over the limit of 1.0 kB (--max-memory)" in run.stderr
