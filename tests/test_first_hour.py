"""Issue 41's first hour and small runs: what a newcomer meets before any result (the README's
install block, the command line's page, the API reference, ``reproduce --list``) and the fixed
costs a small run no longer pays (the bounds' pool, torch imported for the record, plots
measured twice), each checked by what it does, not by how long it takes."""

from __future__ import annotations

import importlib.util
import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from pipealign.benchmarks.reports import plots
from pipealign.benchmarks.running import provenance, runner
from pipealign.benchmarks.spec.config import load_bench_config
from pipealign.cli import main

ROOT = Path(__file__).resolve().parents[1]


def _hook(name: str):
    spec = importlib.util.spec_from_file_location(name, ROOT / "docs" / "hooks" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


# -- the README, the command line's page, the API reference ---------------------------------

def test_the_readme_takes_the_cpu_torch_before_the_install():
    block = re.search(r"```bash\n(.*?)```", (ROOT / "README.md").read_text(), re.S).group(1)
    lines = [line for line in block.splitlines() if line.strip()]
    torch = next(i for i, line in enumerate(lines) if "install torch" in line)
    install = next(i for i, line in enumerate(lines) if 'install -e ".[dev]"' in line)
    assert torch < install
    assert "torch==2.13.0" in lines[torch] and "whl/cpu" in lines[torch]  # .ci/run's pin, CPU build
    assert 'torch==2.13.0' in (ROOT / ".ci" / "run").read_text()


def test_the_command_line_page_is_the_parsers_help_of_this_checkout():
    hook = _hook("cli_reference")
    text = hook.PAGE.read_text()
    assert hook.current_page(text) == text, f"docs/cli.md is stale: run {hook.REFRESH}"
    for verb in ("bench", "report", "evaluate", "check", "reproduce", "perf"):
        assert f"### `pipealign {verb}`" in text


def test_the_command_line_page_goes_stale_when_a_verbs_help_changes(monkeypatch):
    hook = _hook("cli_reference")
    text = hook.PAGE.read_text()
    real = hook.verbs_markdown
    monkeypatch.setattr(hook, "verbs_markdown", lambda: real().replace("run a benchmark config",
                                                                       "run a config"))
    assert hook.current_page(text) != text
    assert "run a config" in hook.current_page(text)
    with pytest.raises(ValueError, match="cli_reference.py"):
        hook.split_page("a page without the markers")


def _documented() -> set[str]:
    return {m for page in (ROOT / "docs" / "reference").glob("*.md")
            for m in re.findall(r"^::: ([\w.]+)", page.read_text(), re.M)}


def test_the_api_reference_documents_every_public_name():
    import pipealign

    documented = _documented()
    wanted = {f"{getattr(pipealign, n).__module__}.{n}" for n in pipealign.__all__} | {
        "pipealign.controllers.base.Controller", "pipealign.controllers.base.ControllerConfig",
        "pipealign.controllers.registry.controller_config", "pipealign.benchmarks.jobs.evaluate.evaluate"}
    missing = sorted(w for w in wanted
                     if w not in documented and w.rsplit(".", 1)[0] not in documented)
    assert not missing, f"docs/reference/*.md lacks {missing}"
    envs = (ROOT / "docs" / "reference" / "envs.md").read_text()
    rig = envs[envs.index("::: pipealign.envs.rig.RigModel"):]
    assert re.match(r"::: pipealign.envs.rig.RigModel\n    options:\n      show_if_no_docstring: true", rig)


def test_sphinx_roles_become_cross_references(tmp_path):
    import griffe
    import yaml

    roles = _hook("sphinx_roles")
    pkg = tmp_path / "rolepkg"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("from rolepkg.inner import Target\n")
    (pkg / "inner.py").write_text(
        'class Target:\n    """A target."""\n\n    def go(self):\n        """Go."""\n\n\n'
        'def user():\n    """Uses :class:`Target`, :meth:`~rolepkg.inner.Target.go` and '
        ':func:`nowhere`."""\n')
    loaded = griffe.load("rolepkg", search_paths=[str(tmp_path)],
                         extensions=griffe.load_extensions(roles.SphinxRoles))
    text = loaded["inner.user"].docstring.value
    assert ":class:" not in text and ":meth:" not in text and ":func:" not in text
    assert '<autoref identifier="rolepkg.inner.Target" optional><code>Target</code></autoref>' in text
    assert '<autoref identifier="rolepkg.inner.Target.go" optional><code>go</code></autoref>' in text
    assert "`nowhere`" in text  # names nothing: code, not a dangling reference
    options = yaml.safe_load((ROOT / "mkdocs.yml").read_text().replace("!!python", "#"))
    handler = next(p["mkdocstrings"] for p in options["plugins"] if isinstance(p, dict)
                   and "mkdocstrings" in p)["handlers"]["python"]["options"]
    assert "docs/hooks/sphinx_roles.py:SphinxRoles" in handler["extensions"]


def test_reproduce_list_opens_with_a_header(tmp_path, capsys):
    manifest = tmp_path / "manifest.yaml"
    manifest.write_text("artefacts:\n- {name: table, path: results/table1.md, command: [table1], "
                        "inputs: [], provenance: [], check: none, why_not_checked: code only}\n")
    assert main(["reproduce", "--list", "--manifest", str(manifest)]) == 0
    header, row = capsys.readouterr().out.splitlines()[:2]
    assert header.split() == ["artefact", "inputs", "check", "episode", "code", "command"]
    assert row.startswith("table") and "pipealign table1" in row


# -- the band on a failure's plot ------------------------------------------------------------

def test_every_failure_plot_draws_its_tasks_band(tmp_path, monkeypatch):
    drawn = {}
    monkeypatch.setattr(plots, "save_png", lambda fig, path: drawn.setdefault(path.name, fig))
    t = np.arange(100) * 0.02
    arrays = {"t_s": t, "true_centre_mm": np.c_[3.0 * np.exp(-t), np.full(100, 0.9)],
              "segments_s": np.array([0.0])}
    key = ("loose", "pid_pbvs", "random-0000", 0)
    results = {key: {"ok": True, "failure": None, "arrays": arrays}}
    rows = [{"variant": "loose", "controller": "pid_pbvs", "scenario": "random-0000",
             "training_seed": 0, "score": 0.0}]
    plots.failures(tmp_path, results, rows, [True], {"loose": 0.7}.__getitem__)
    fig = drawn["failure_pid_pbvs.png"]
    bands = [line for ax in fig.axes for line in ax.get_lines()
             if np.allclose(line.get_ydata(), 0.7) and "band" in line.get_label()]
    assert bands, "the failure plot does not draw the task's 0.7 mm band"




def test_the_aggregate_plot_takes_an_interval_that_misses_its_point(tmp_path, monkeypatch):
    """With one scenario a task the interval equals the point up to rounding, or a percentile
    interval may leave it: the plot draws the bar to the point, never refuses (the wheel's
    `evaluate --scenarios 1` did)."""
    drawn = {}
    monkeypatch.setattr(plots, "save_png", lambda fig, path: drawn.setdefault(path.name, fig))
    est = 0.7281437125748503
    plots.aggregate_intervals.__wrapped__(tmp_path / "aggregate.png", [
        ("law", est, est + 1e-16, est + 1e-16), ("other", 0.5, 0.52, 0.6), ("fine", 0.4, 0.3, 0.5)])
    assert "aggregate.png" in drawn

# -- a report rebuilt in place keeps no plot of an entry it no longer has ---------------------

def test_a_rebuilt_folder_drops_the_plots_of_entries_it_did_not_draw(tmp_path):
    for name in ("fig7_ppo.settle.png", "failure_ppo.settle.png", "fig7_mpc.png",
                 "failure_mpc.png", "overlay.png", "fig7_notes.txt"):
        (tmp_path / name).write_bytes(b"x")
    (tmp_path / "failure_dir.png").mkdir()  # not a plot: left alone
    gone = plots.drop_other_entry_plots(tmp_path, {"fig7_mpc.png"})
    assert gone == ["failure_mpc.png", "failure_ppo.settle.png", "fig7_ppo.settle.png"]
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "failure_dir.png", "fig7_mpc.png", "fig7_notes.txt", "overlay.png"]
    # a run none of whose episodes ran draws nothing, and leaves no earlier run's plot either
    plots.plot_all(tmp_path, None, {("nominal", "mpc", "s0", 0): {"ok": False}}, [], [])
    assert sorted(p.name for p in tmp_path.iterdir()) == ["failure_dir.png", "fig7_notes.txt", "overlay.png"]


def test_the_committed_suite_holds_plots_of_its_own_entries_only():
    from pipealign.benchmarks.spec.config import load_bench_config

    root = Path(__file__).resolve().parents[1]
    entries = {c.key for c in load_bench_config(root / "configs" / "suite.yaml").controllers}
    folder = root / "results" / "suite"
    named = {re.sub(r"^(fig7|failure)_|\.png$", "", p.name)
             for pattern in ("fig7_*.png", "failure_*.png") for p in folder.glob(pattern)}
    assert named and named <= entries, sorted(named - entries)

# -- small runs: the bounds, the numerics record ----------------------------------------------

@pytest.fixture(scope="module")
def one_scenario():
    return load_bench_config(ROOT / "configs" / "quick.yaml", ["scenarios.n=1"])


def test_bounds_are_solved_in_process_then_read_from_the_store_bit_for_bit(one_scenario, tmp_path,
                                                                          monkeypatch):
    from pipealign.controllers import oracle

    def no_pool(workers):
        raise AssertionError("a pool started for one segment problem")

    monkeypatch.setattr(runner, "process_pool", no_pool)
    solved = runner.oracle_bounds(one_scenario, workers=2, store=tmp_path)
    assert set(solved) == {("base", "random-0000")} and all(x > 0 for x in solved["base", "random-0000"])
    (file,) = (tmp_path / "bounds").glob("*.json")

    def no_solve(*args, **kwargs):
        raise AssertionError("solved again")

    monkeypatch.setattr(oracle, "min_settling_steps", no_solve)
    read = runner.oracle_bounds(one_scenario, workers=2, store=tmp_path)
    assert {k: [x.hex() for x in v] for k, v in read.items()} == {
        k: [x.hex() for x in v] for k, v in solved.items()}
    doc = json.loads(file.read_text())  # a file naming another problem is not believed
    doc["job"] = doc["job"].replace("[", "[0.5, ", 1)
    file.write_text(json.dumps(doc))
    with pytest.raises(AssertionError, match="solved again"):
        runner.oracle_bounds(one_scenario, workers=2, store=tmp_path)


def test_the_numerics_record_imports_no_torch_for_a_run_of_no_learned_entry():
    code = ("import sys; from pipealign.benchmarks.running.provenance import numerics; "
            "n = numerics(torch=False); assert 'torch' not in sys.modules, 'torch imported'; "
            "print(n['torch'])")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr[-2000:]
    assert done.stdout.strip() == provenance.TORCH_NOT_LOADED


def test_which_runs_record_torch_and_how_records_compare(one_scenario):
    assert not provenance.uses_torch(one_scenario)
    assert provenance.uses_torch(load_bench_config(ROOT / "configs" / "paper.yaml"))
    kernels = {"cpu_capability": "AVX2", "blas": "mkl", "mkl_version": "2024"}
    base = {"blas": [], "cpu": {"model": "m", "simd": []}, "env": {}}
    loaded, other = {**base, "torch": kernels}, {**base, "torch": {**kernels, "blas": "open"}}
    not_loaded = {**base, "torch": provenance.TORCH_NOT_LOADED}
    assert provenance.numerics_differences(loaded, not_loaded) == []  # a run without torch
    assert provenance.numerics_differences(not_loaded, loaded) == []
    assert provenance.numerics_differences(loaded, other)[0].startswith("torch")


def test_perf_prints_the_fixed_costs_of_a_small_run():
    from pipealign.benchmarks.jobs import perf

    table = perf.format_table({"640x640": {}, "small_run": {
        "bench_quick_empty_store": {"wall_s": 4.5, "load_1m": 0.3},
        "report_rebuild": {"wall_s": 1.5, "load_1m": 0.2}}})
    assert "bench_quick_empty_store" in table and "4.50 s wall at load 0.3" in table
    assert "target: <= 2 s idle" in table


def test_perf_small_runs_records_each_figures_median_range_and_share_under_target(tmp_path, monkeypatch,
                                                                                capsys):
    """``perf --small-runs N``: N fresh small runs, each figure's median and range, how many met
    the target, and the provenance the page quoting it needs; written atomically with --out."""
    from pipealign.benchmarks.jobs import small_runs

    walls = iter([4.0, 1.0, 6.0, 2.5, 4.8, 1.9])  # (quick, rebuild) per run
    monkeypatch.setattr(small_runs, "small_run_benchmark", lambda root, flag: {
        "bench_quick_empty_store": {"wall_s": next(walls), "load_1m": 0.4, "cpu_s": 5.0},
        "report_rebuild": {"wall_s": next(walls), "load_1m": 0.5},
        "import_bench_job": {"wall_s": 0.7, "load_1m": 0.5}})
    cold = []
    monkeypatch.setattr(small_runs, "first_run", lambda root: cold.append(root) or {
        "bench_quick_empty_numba_cache": {"wall_s": 28.0, "load_1m": 0.4, "cpu_s": 27.0}})
    out = tmp_path / "perf" / "small_runs.json"
    assert main(["perf", "--small-runs", "3", "--out", str(out)]) == 0
    assert len(cold) == 1  # the first run with numba's cache empty: once, not per repeat
    assert "every kernel compiled" in capsys.readouterr().out
    record = json.loads(out.read_text())
    quick, rebuild = record["summary"]["bench_quick_empty_store"], record["summary"]["report_rebuild"]
    assert (quick["median_s"], quick["min_s"], quick["max_s"]) == (4.8, 4.0, 6.0)
    assert quick["under_target"] == "2 of 3" and rebuild["under_target"] == "2 of 3"
    assert record["summary"]["import_bench_job"]["under_target"] is None  # no target set
    assert quick["cpu_median_s"] == 5.0 and "cpu_median_s" not in rebuild  # recorded where measured
    assert len(record["runs"]) == 3 and "git_commit" in record and "numerics" in record
    assert record["targets"]["report_rebuild"] == "<= 2 s idle"
    assert record["first_run"]["bench_quick_empty_numba_cache"]["wall_s"] == 28.0
    assert not list(out.parent.glob("*.tmp*"))


@pytest.mark.parametrize("argv, says", [
    (["perf", "--small-runs", "0"], "--small-runs: 0: at least 1 run"),
    (["perf", "--out", "x.json"], "--out: writes the --small-runs record"),
    (["perf", "--small-runs", "2", "--long"], "--small-runs: times the small runs alone"),
    (["perf", "--small-runs", "2", "--out", "."], "--out: . is a folder")])
def test_perf_small_runs_refuses_bad_arguments_in_one_line(argv, says, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert says in err and len(err.splitlines()) == 1 and not (tmp_path / "x.json").exists()


def test_a_plot_of_the_same_inputs_is_not_drawn_again_unless_its_png_changed(tmp_path, monkeypatch):
    calls = []
    real = plots.save_png
    monkeypatch.setattr(plots, "save_png", lambda fig, path: (calls.append(path.name), real(fig, path)))
    rows = [{"controller": c, "score": s, "steady_state_error_mm": 0.1}
            for c, s in (("a", 0.5), ("b", 0.7))]
    path = tmp_path / "boxplots.png"
    plots.boxplots(path, rows)
    first = path.read_bytes()
    plots.boxplots(path, rows)  # the same rows: kept as drawn
    assert calls == ["boxplots.png"] and path.read_bytes() == first
    path.write_bytes(first[:-10])  # a PNG damaged since: drawn again
    plots.boxplots(path, rows)
    assert len(calls) == 2 and path.read_bytes() == first
    plots.boxplots(path, [{**rows[0], "score": 0.1}, rows[1]])  # other rows: drawn again
    assert len(calls) == 3 and path.read_bytes() != first
    (tmp_path / plots.PLOT_SOURCES).write_text("{not json")  # an unreadable record: drawn again
    plots.boxplots(path, rows)
    assert len(calls) == 4 and path.read_bytes() == first


def test_the_bench_job_and_every_law_import_no_heavy_library_until_used():
    """A small run's fixed cost: python-control (its design is kept on disk), OSQP and
    scipy.sparse (MPC's, the oracle's), pyplot and torch load only when a run needs them."""
    heavy = ("control", "osqp", "scipy.sparse", "matplotlib.pyplot", "torch", "scipy.optimize")
    code = ("import sys; import pipealign.benchmarks.jobs.bench, pipealign.controllers; "
            f"print([m for m in {heavy!r} if m in sys.modules])")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr[-2000:]
    assert done.stdout.strip() == "[]"


def test_perf_prints_a_figure_that_has_no_target_without_one():
    """perf --long measures the residual's training speed for the record; no issue set it a
    target, and the table (printed after minutes of measuring) must not fail on it."""
    from pipealign.benchmarks.jobs import perf

    fig = {"steps_per_s": 11000.0, "steps_per_cpu_s": 10500.0, "n_envs": 256,
           "load_before": 0.3, "load_after": 1.1}
    table = perf.format_table({"640x640": {}, "training": {"ppo_residual": fig, "ppo_suite_fast": fig},
                               "workloads": {"paper_bench": {"wall_s": 70.0, "on": "2 workers"},
                                             "some_new_job": {"wall_s": 1.0, "on": "one process"}}})
    lines = {line.split()[1] if line.startswith("train") else line.split()[0]: line
             for line in table.splitlines()}
    assert "11000 env steps/s" in lines["ppo_residual"] and "target" not in lines["ppo_residual"]
    assert "target: >= 20000/s" in lines["ppo_suite_fast"]
    assert "target: <= 75 s" in lines["paper_bench"] and "target" not in lines["some_new_job"]
