"""Check Snakemake's HTML report in a real browser (headless Chromium) and take its screenshots.

``python -m pipeline.check_report --report results/report.html [--screenshots docs/figures]``
renders the report as a reader's browser does and checks that

* the landing page shows every shape's quality table: per method a row with its quad count and
  its scaled Jacobian min, 1st percentile and mean as ``evaluate/<method>.json`` has them;
* every picture of the results folder is in the page (its bytes, base64, in the report's data),
  and one shape's quad picture is shown as an ``<img>`` once its category is opened;

and with ``--screenshots`` writes ``report_landing.png`` and ``report_shape.png``. Exit status
0 when everything is found, 1 with one line per missing item, 2 when Chromium is not installed
(Debian: ``apt-get install chromium``) or the report is missing.
"""

from __future__ import annotations

import argparse
import base64
import json
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

#: Chromium's flags for a quiet, offline, sandbox-free headless run.
CHROMIUM_FLAGS = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--hide-scrollbars",
    "--virtual-time-budget=8000",
)
#: The picture a shape's screenshot opens, and its report category.
SHAPE_PICTURE = ("figures/quads.png", "3. quad meshes")


def chromium() -> str:
    """The Chromium executable on ``PATH``."""
    for name in ("chromium", "chromium-browser", "google-chrome"):
        found = shutil.which(name)
        if found:
            return found
    raise FileNotFoundError("chromium not found; install it (Debian: apt-get install chromium)")


def browse(page: Path, *args: str, window: tuple[int, int] = (1500, 1100)) -> str:
    """Run headless Chromium on ``page`` with ``args`` (``--dump-dom``, ``--screenshot=...``)
    in a fresh profile; returns its standard output (the DOM for ``--dump-dom``)."""
    with tempfile.TemporaryDirectory() as profile:
        proc = subprocess.run(
            [
                chromium(),
                *CHROMIUM_FLAGS,
                f"--user-data-dir={profile}",
                f"--window-size={window[0]},{window[1]}",
                *args,
                page.resolve().as_uri(),
            ],
            capture_output=True,
            text=True,
            timeout=300,
        )
    if proc.returncode != 0:
        raise RuntimeError(f"chromium failed on {page}: {proc.stderr.strip().splitlines()[-1:]}")
    return proc.stdout


def with_shape_page(report: Path, out: Path, shape: str) -> Path:
    """A copy of the report that opens ``shape``'s quad picture once loaded (the report's own
    app calls, as a click on the picture does)."""
    target = f"{shape}/{SHAPE_PICTURE[0]}"
    script = (
        "<script>window.addEventListener('load', () => setTimeout(() => {"
        f"const p = Object.keys(results).find(k => k.endsWith({json.dumps(target)}));"
        f"app.showCategory({json.dumps(SHAPE_PICTURE[1])});"
        "app.setView({content: 'img', contentPath: results[p].data_uri, resultPath: p});"
        "}, 500));</script>"
    )
    # the last </body> is the page's (the embedded libraries hold the string too)
    head, tag, tail = report.read_text(encoding="utf-8").rpartition("</body>")
    out.write_text(head + script + tag + tail, encoding="utf-8")
    return out


def quality_rows(results: Path) -> dict[tuple[str, str], list[str]]:
    """Per (shape, method) the cells its quality row must start with: the method, the quad
    count, SJ min, SJ 1% and SJ mean as the report formats them."""
    rows = {}
    for f in sorted(results.glob("*/evaluate/*.json")):
        s = json.loads(f.read_text())
        rows[(f.parent.parent.name, f.stem)] = [
            f.stem,
            str(s["quads"]),
            f"{s['sj_min']:.3f}",
            f"{s['sj_p1']:.3f}",
            f"{s['sj_mean']:.3f}",
        ]
    return rows


def check(report: Path, results: Path, screenshots: Path | None = None) -> list[str]:
    """What the rendered report lacks (empty: all there); screenshots written when asked."""
    problems = []
    dom = browse(report, "--dump-dom")
    # the rendered app only: the report's scripts hold the same HTML as data
    app = dom[dom.find('id="app"') :]
    landing = app[: app.find("<script")]
    if "<table" not in landing:
        problems.append(f"{report}: the landing page did not render")
    rows = quality_rows(results)
    if not rows:
        problems.append(f"{results}: no evaluate/<method>.json to compare with")
    for (shape, _), cells in rows.items():
        pattern = "".join(rf"<td>{re.escape(c)}</td>\s*" for c in cells)
        if not re.search(pattern, landing):
            problems.append(f"landing page: no quality row {' | '.join(cells)} ({shape})")
    pictures = sorted(results.rglob("*.png"))
    for png in pictures:
        if base64.b64encode(png.read_bytes()).decode() not in dom:
            problems.append(f"{png}: not in the report")
    shapes = sorted({shape for shape, _ in rows})
    with tempfile.TemporaryDirectory() as tmp:
        if shapes:
            page = with_shape_page(report, Path(tmp) / "shape.html", shapes[0])
            shown = browse(page, "--dump-dom")
            png = results / shapes[0] / SHAPE_PICTURE[0]
            data = base64.b64encode(png.read_bytes()).decode()[:200]
            if not re.search(
                r"<img[^>]+src=\"data:image/png[^\"]*base64," + re.escape(data), shown
            ):
                problems.append(f"{png}: not shown when its category is opened")
            if screenshots is not None:
                browse(page, f"--screenshot={screenshots.resolve() / 'report_shape.png'}")
        if screenshots is not None:
            browse(report, f"--screenshot={screenshots.resolve() / 'report_landing.png'}")
    return problems


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--report", type=Path, default=Path("results/report.html"))
    p.add_argument("--results", type=Path, help="results folder (default: the report's)")
    p.add_argument("--screenshots", type=Path, help="folder for the two screenshots")
    a = p.parse_args(argv)
    results = a.results or a.report.parent
    try:
        if not a.report.is_file():
            raise FileNotFoundError(f"{a.report}: no such report (snakemake --report {a.report})")
        chromium()
        if a.screenshots is not None:
            a.screenshots.mkdir(parents=True, exist_ok=True)
        problems = check(a.report, results, a.screenshots)
    except (FileNotFoundError, RuntimeError) as exc:
        print(f"check_report: {exc}", file=sys.stderr)
        return 2
    for line in problems:
        print(line, file=sys.stderr)
    if not problems:
        print(
            f"{a.report}: quality tables of {len(quality_rows(results))} quad meshes and all "
            "pictures present in the rendered page"
        )
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
