"""The HTML reports in a real browser: headless Chromium (Debian's ``chromium``) loads each page,
the page's own script marks how many images loaded, the DOM must hold every controller's row,
and a screenshot must not be blank. ``.ci/run`` installs Chromium and sets
``PIPEALIGN_REQUIRE_BROWSER=1``, so in CI a missing browser fails instead of skipping."""

import csv
import os
import re
import shutil
import subprocess
from pathlib import Path

import cv2
import numpy as np
import pytest

from pipealign.cli import main

ROOT = Path(__file__).resolve().parents[1]
CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
if CHROMIUM is None and os.environ.get("PIPEALIGN_REQUIRE_BROWSER"):
    raise RuntimeError("PIPEALIGN_REQUIRE_BROWSER is set but no chromium is on PATH")
pytestmark = pytest.mark.skipif(CHROMIUM is None, reason="no chromium (apt-get install chromium)")

FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--hide-scrollbars",
         "--virtual-time-budget=5000"]


def dom(page: Path) -> str:
    out = subprocess.run([CHROMIUM, *FLAGS, "--dump-dom", page.as_uri()], capture_output=True,
                         text=True, timeout=120)
    assert out.returncode == 0, out.stderr[-2000:]
    return out.stdout


def screenshot(page: Path, path: Path) -> np.ndarray:
    subprocess.run([CHROMIUM, *FLAGS, "--window-size=1200,1400", f"--screenshot={path}",
                    page.as_uri()], capture_output=True, timeout=120, check=True)
    image = cv2.imread(str(path))
    assert image is not None, f"no screenshot of {page}"
    return image


def check_page(page: Path, controllers: list[str], tmp_path: Path) -> None:
    html = dom(page)
    body = re.search(r"<body([^>]*)>", html).group(1)
    images = int(re.search(r'data-images="(\d+)"', body).group(1))
    loaded = int(re.search(r'data-images-loaded="(\d+)"', body).group(1))
    assert images == loaded, f"{page}: {images - loaded} of {images} images did not load"
    for c in controllers:
        assert f'data-controller="{c}"' in html, f"{page}: no row for {c}"
    shot = screenshot(page, tmp_path / f"{page.parent.name}_{page.stem}.png")
    assert shot.std() > 10, f"{page}: the screenshot is blank"


def test_a_fresh_report_renders_with_every_row_and_image(tmp_path):
    out = tmp_path / "results" / "quick"
    assert main(["bench", str(ROOT / "configs" / "quick.yaml"), "--store", str(tmp_path / "s"),
                 "--out", str(out), "--no-progress"]) == 0
    with open(out / "summary.csv") as f:
        controllers = sorted({r["controller"] for r in csv.DictReader(f)})
    check_page(out / "report.html", controllers, tmp_path)
    assert 'data-images="0"' not in dom(out / "report.html")
    assert not (out.parent / "index.html").exists()  # bench rebuilds the index of results/ only
    assert main(["index", str(out.parent)]) == 0
    index = dom(out.parent / "index.html")
    assert 'href="quick/report.html"' in index and "Other runs in this folder" in index
    assert 'data-benchmark="quick"' not in index  # a smoke test is listed, never ranked
    check_page(out.parent / "index.html", [], tmp_path)


SHIPPED = sorted(p.parent for p in (ROOT / "results").glob("*/summary.csv"))


@pytest.mark.parametrize("folder", SHIPPED, ids=[p.name for p in SHIPPED])
def test_every_shipped_report_renders(folder, tmp_path):
    with open(folder / "summary.csv") as f:
        controllers = sorted({r["controller"] for r in csv.DictReader(f)})
    check_page(folder / "report.html", controllers, tmp_path)


def test_the_shipped_index_links_every_report_and_leads_with_the_suite(tmp_path):
    index = ROOT / "results" / "index.html"
    html = dom(index)
    for folder in SHIPPED:
        assert f'href="{folder.name}/report.html"' in html
    with open(ROOT / "results" / "suite" / "leaderboard.csv") as f:
        board = list(csv.DictReader(f))
    assert html.index("Leaderboard: the task suite") < html.index("The other benchmarks")
    assert '<a href="suite/report.html">Leaderboard: the task suite' in html  # not another leaderboard
    for task in {r["task"] for r in board} - {"aggregate"}:
        assert f'data-task="{task}"' in html, task
    check_page(index, sorted({r["controller"] for r in board}), tmp_path)


def test_the_suite_report_leads_with_its_leaderboard_and_tracking_tasks_show_tracking():
    html = dom(ROOT / "results" / "suite" / "report.html")
    assert html.index("<h2>Leaderboard</h2>") < html.index("<details>") < html.index("Across variants")
    assert "hsl(" in html  # the cells are colour-scaled
    vibration = html[html.index("<summary>vibration"):].split("</details>")[0]
    assert "tracking RMS mm" in vibration and "not settled" not in vibration and "inf" not in vibration
    # Every entry with an episode to inspect shows its worst one, and inspect.npz (or, for the
    # first scenario, trajectories.npz) holds it.
    import json

    import numpy as np

    from pipealign.benchmarks.reports.report import inspected

    cfg = json.loads((ROOT / "results" / "suite" / "run.json").read_text())["config"]
    tracking = {v["label"] for v in cfg["variants"] if v.get("score") == "tracking"}
    with open(ROOT / "results" / "suite" / "episodes.csv") as f:
        rows = [{**r, "failed": r["failed"] == "True", "success": r["success"] == "True"}
                for r in csv.DictReader(f)]
    bad = [r for r in rows if inspected(r, tracking)]
    assert bad, "the suite has failures to inspect"
    stored = set()
    for name in ("trajectories.npz", "inspect.npz"):
        with np.load(ROOT / "results" / "suite" / name) as z:
            stored |= {k.rsplit("/", 1)[0] for k in z.files}
    for c in sorted({r["controller"] for r in bad}):
        assert f'alt="failure_{c}"' in html, c
    from pipealign.benchmarks.reports.report import INSPECT_PER_CELL

    cells: dict = {}
    for r in bad:
        if not r["failed"]:
            key = f"{r['variant']}:{r['controller']}/{r['scenario']}/{r['training_seed']}"
            cells.setdefault((r["variant"], r["controller"]), []).append(key in stored)
    short = {c: (sum(s), len(s)) for c, s in cells.items() if sum(s) < min(len(s), INSPECT_PER_CELL)}
    assert not short, short  # each task x entry keeps its failures up to the cap
