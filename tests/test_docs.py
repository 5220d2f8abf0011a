"""The documentation: the site builds strictly, a browser opens it, and the commands on the
pages a newcomer follows (getting started, the tutorials) run as written.

A tested page's ``bash`` and ``python`` blocks run in order, in one truly empty folder outside
the checkout, as a user with only the installed package runs them: ``configs/quick.yaml`` and
the suite's reference (``results/suite/``) come from the package's data
(``benchmarks/spec/packaged.py``), and results land in the folder, never in the repository's
``results/``. ``console`` and ``text`` blocks are shown, not run; ``pip install`` lines are
skipped (the tests run installed; tests/test_installed_package.py checks and evaluates a
controller file the same way against the built wheel)."""

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
TESTED_PAGES = ["getting-started.md", "evaluate.md"]
FENCE = re.compile(r"^```(bash|python)\n(.*?)^```$", re.S | re.M)


def blocks(page: str) -> list[tuple[str, str]]:
    return FENCE.findall((ROOT / "docs" / page).read_text())


def _runnable_shell(code: str) -> str:
    return "\n".join(line for line in code.splitlines()
                     if not re.match(r"\s*(python -m )?pip install", line))


def test_the_tested_pages_have_commands_and_the_fence_finds_them():
    for page in TESTED_PAGES:
        kinds = [k for k, _ in blocks(page)]
        assert "bash" in kinds and "python" in kinds, page
        # Every fence is a known kind at the line's start: a block the pattern misses never runs.
        fences = re.findall(r"^\s*```(.*)$", (ROOT / "docs" / page).read_text(), re.M)
        opening = fences[::2]
        assert all(f in ("bash", "python", "console", "text") for f in opening), (page, opening)
        assert not re.search(r"^[ \t]+```", (ROOT / "docs" / page).read_text(), re.M), page
    assert _runnable_shell("python -m pip install x\npipealign list") == "pipealign list"


@pytest.mark.parametrize("page", TESTED_PAGES)
def test_a_pages_commands_run_as_written(page, tmp_path):
    assert not any(tmp_path.iterdir())  # nothing of the checkout copied in: what a user has
    env = {**os.environ, "COLUMNS": "100",
           "PATH": os.pathsep.join([str(Path(sys.executable).parent), os.environ.get("PATH", "")])}
    for i, (kind, code) in enumerate(blocks(page), 1):
        if kind == "bash":
            argv = ["bash", "-euo", "pipefail", "-c", _runnable_shell(code)]
        else:
            script = tmp_path / f"block{i}.py"
            script.write_text(code)
            argv = [sys.executable, str(script)]
        done = subprocess.run(argv, cwd=tmp_path, env=env, capture_output=True, text=True,
                              timeout=600)
        assert done.returncode == 0, (f"{page}, block {i} ({kind}) failed:\n{code}\n--- stdout\n"
                                      f"{done.stdout[-3000:]}\n--- stderr\n{done.stderr[-3000:]}")


@pytest.fixture(scope="module")
def site(tmp_path_factory) -> Path:
    if subprocess.run([sys.executable, "-c", "import mkdocs"], capture_output=True).returncode:
        pytest.skip("mkdocs is not installed (pip install -e '.[dev]')")
    out = tmp_path_factory.mktemp("site")
    done = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(out)],
                          cwd=ROOT, capture_output=True, text=True, timeout=300,
                          env={**os.environ, "NO_MKDOCS_2_WARNING": "1"})
    assert done.returncode == 0, done.stderr[-4000:]
    return out


def test_the_site_builds_strictly_with_every_page(site):
    import yaml

    nav = yaml.safe_load((ROOT / "mkdocs.yml").read_text())["nav"]

    def pages(items):
        for item in items:
            for value in item.values():
                yield from (pages(value) if isinstance(value, list) else [value])

    for page in pages(nav):
        assert (site / page.replace(".md", ".html")).is_file(), page
    cli = (site / "cli.html").read_text()
    for verb in ("bench", "report", "list", "reproduce", "tune", "train", "serve", "perf"):
        assert f"pipealign {verb}" in cli, f"the command line page lacks {verb}"
    api = (site / "reference" / "benchmarks.html").read_text()
    assert "settling_time" in api  # mkdocstrings read the docstrings


def test_a_browser_opens_the_site(site, tmp_path):
    from test_report_browser import CHROMIUM, dom, screenshot

    if CHROMIUM is None:
        pytest.skip("no chromium (apt-get install chromium)")
    index = dom(site / "index.html")
    assert "Getting started" in index and "Evaluate your controller" in index
    concepts = dom(site / "concepts.html")
    assert "observation" in concepts.lower() and "<table" in concepts
    assert screenshot(site / "concepts.html", tmp_path / "concepts.png").std() > 10
