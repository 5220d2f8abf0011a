"""The design's rules (docs/design.md) that are cheaper to check than to remember.

The import contracts (rooms and layers) are import-linter's, in ``pyproject.toml``; this file
checks what it does not: private names stay in their module, the rooms stay small, importing a
controller loads no world, and nothing points outside the repository.
"""

import ast
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE_DIRS = ("envs", "controllers", "benchmarks", "pipealign")


def package_files() -> list[Path]:
    return sorted(p for d in PACKAGE_DIRS for p in (ROOT / d).rglob("*.py"))


def _private(name: str) -> bool:
    return name.startswith("_") and not (name.startswith("__") and name.endswith("__"))


def defined_private_names(tree: ast.AST) -> set[str]:
    """Private names a module defines: functions, classes, assignments, attributes of its own."""
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef | ast.ClassDef):
            out.add(node.name)
        elif isinstance(node, ast.Name) and isinstance(node.ctx, ast.Store):
            out.add(node.id)
        elif isinstance(node, ast.Attribute) and isinstance(node.ctx, ast.Store):
            out.add(node.attr)
        elif isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
            out.add(node.target.id)
    return {n for n in out if _private(n)}


def test_no_private_name_is_used_across_modules():
    """``from pipealign... import _x`` is refused, and so is ``obj._x`` where ``_x`` is a private
    name that another of the package's modules defines (third-party privates are not ours to
    police here)."""
    trees = {p: ast.parse(p.read_text()) for p in package_files()}
    defined = {p: defined_private_names(t) for p, t in trees.items()}
    everywhere = set().union(*defined.values())
    bad = []
    for path, tree in trees.items():
        rel = path.relative_to(ROOT)
        for node in ast.walk(tree):
            ours = isinstance(node, ast.ImportFrom) and (
                node.level or (node.module or "").startswith("pipealign"))
            if ours:
                bad += [f"{rel}:{node.lineno} imports {a.name}" for a in node.names if _private(a.name)]
            elif (isinstance(node, ast.Attribute) and _private(node.attr)
                  and node.attr in everywhere and node.attr not in defined[path]):
                bad.append(f"{rel}:{node.lineno} uses .{node.attr} of another module")
    assert not bad, "private names used across modules:\n" + "\n".join(bad)


def test_the_private_name_check_catches_a_violation():
    tree = ast.parse("from pipealign.envs.world.render import _noise_bank\nx = cam._cache\n")
    imported = [a.name for n in ast.walk(tree) if isinstance(n, ast.ImportFrom) for a in n.names]
    assert any(_private(n) for n in imported)
    assert "_cache" not in defined_private_names(tree)


def test_no_package_file_is_over_500_lines():
    long = {str(p.relative_to(ROOT)): n for p in package_files()
            if (n := len(p.read_text().splitlines())) > 500}
    assert not long, long
    assert len((ROOT / "envs" / "pipe_align_env.py").read_text().splitlines()) <= 320
    cli = {p.name: n for p in (ROOT / "pipealign" / "cli").glob("*.py")
           if (n := len(p.read_text().splitlines())) > 300}
    assert not cli, f"a CLI module over about 300 lines: {cli}"


def test_importing_a_controller_loads_no_world_env_or_protocol():
    code = ("import sys, pipealign.controllers.pid_pbvs, pipealign.controllers.ibvs, "
            "pipealign.controllers.mpc\n"
            "print(sorted(m for m in sys.modules if m.startswith('pipealign.envs.')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    loaded = eval(out.stdout)  # noqa: S307 - our own subprocess printed a list literal
    assert not [m for m in loaded if m.split(".")[2] in ("world", "seed_protocol", "pipe_align_env",
                                                         "sensors", "config")], loaded
    assert "pipealign.envs.rig" in loaded


def test_the_old_flat_module_paths_are_gone():
    """0.2.0 removed the deprecated aliases (``pipealign.envs.camera`` and so on)."""
    import pipealign.envs
    from pipealign.envs import OcamCamera
    from pipealign.envs.sensing import camera

    assert OcamCamera is camera.OcamCamera
    with pytest.raises(ModuleNotFoundError):
        __import__("pipealign.envs.render")
    assert not hasattr(pipealign.envs, "MOVED")


# Paths that would only resolve beside this checkout (the seed's folder and its files).
OUTSIDE = re.compile(r"\.\./shared|shared/seed|shared/design|facts\.md|paper\.md\b")


def test_no_reference_points_outside_the_repository():
    files = [*package_files(), *(ROOT / "tests").rglob("*.py"), *(ROOT / "configs").rglob("*.yaml"),
             ROOT / "README.md", *(ROOT / "docs").glob("*.md")]
    me = Path(__file__).resolve()
    hits = [f"{p.relative_to(ROOT)}:{i}" for p in files if p.resolve() != me
            for i, line in enumerate(p.read_text().splitlines(), 1) if OUTSIDE.search(line)]
    assert not hits, hits


@pytest.mark.parametrize("module, line, contract", [
    ("benchmarks/reports/plots.py", "from pipealign.benchmarks.running import runner",
     "benchmarks: the jobs above reports and running"),
    ("benchmarks/analysis/metrics.py", "from pipealign.benchmarks.reports import report",
     "benchmarks: the jobs above reports and running"),
    ("benchmarks/spec/config.py", "from pipealign.benchmarks.analysis import stats",
     "benchmarks: the jobs above reports and running"),
    ("pipealign/cli/sensing.py", "from pipealign.cli import run",
     "the CLI's verbs share only its argument helpers"),
])
def test_the_import_contracts_catch_a_room_that_reaches_up(tmp_path, module, line, contract):
    """.ci/lint-imports on a copy of the tree with one forbidden import added fails, naming the
    contract; the tree as it is passes."""
    import shutil

    if shutil.which("lint-imports") is None:
        pytest.skip("import-linter is not installed (pip install -e '.[dev]')")
    for name in (*PACKAGE_DIRS, ".ci"):
        shutil.copytree(ROOT / name, tmp_path / name, ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copy(ROOT / "pyproject.toml", tmp_path / "pyproject.toml")
    ok = subprocess.run([str(tmp_path / ".ci" / "lint-imports")], capture_output=True, text=True)
    assert ok.returncode == 0, ok.stdout[-2000:]
    path = tmp_path / module
    path.write_text(path.read_text() + f"\n{line}  # noqa: E402\n")
    bad = subprocess.run([str(tmp_path / ".ci" / "lint-imports")], capture_output=True, text=True)
    assert bad.returncode != 0
    verdicts = " ".join(bad.stdout.split())  # import-linter wraps long contract names
    verdict = re.search(re.escape(contract) + r"(?:(?!KEPT|BROKEN).)*\b(KEPT|BROKEN)\b", verdicts)
    assert verdict and verdict.group(1) == "BROKEN", bad.stdout[-2000:]


def test_the_map_names_every_module_of_the_harness_and_the_cli():
    """docs/design.md finds a module's room in one step: each module of ``benchmarks/``'s
    rooms and of ``pipealign/cli/`` is named on its room's row."""
    rows = {line.split("|")[1].strip(" `"): line for line in
            (ROOT / "docs" / "design.md").read_text().splitlines() if line.startswith("| `")}
    missing = []
    for room in ("spec", "analysis", "running", "reports", "jobs"):
        row = rows.get(f"benchmarks/{room}/", "")
        missing += [f"benchmarks/{room}/{p.name}" for p in sorted((ROOT / "benchmarks" / room).glob("*.py"))
                    if p.name != "__init__.py" and f"`{p.name}`" not in row]
    cli = rows.get("pipealign/cli/", "")
    missing += [f"pipealign/cli/{p.name}" for p in sorted((ROOT / "pipealign" / "cli").glob("*.py"))
                if p.stem not in ("__init__", "__main__") and f"`{p.stem}`" not in cli
                and f"`{p.name}`" not in cli]
    assert not missing, f"docs/design.md does not place: {missing}"
