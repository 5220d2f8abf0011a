import csv
import json
from pathlib import Path

import numpy as np
import pytest

from pipealign.benchmarks.analysis.tolerances import (
    compare_episode_rows,
    compare_trajectories,
    format_deviations,
)
from pipealign.benchmarks.jobs.reproduce import bench_tolerance_context
from pipealign.benchmarks.running import runner
from pipealign.benchmarks.running.provenance import numerics, numerics_differences
from pipealign.benchmarks.spec.config import apply_set, load_bench_config
from pipealign.benchmarks.spec.scenarios import scenarios
from pipealign.cli import main

CONFIGS = Path(__file__).resolve().parents[1] / "configs"

TINY = """
name: tiny
env: {preset: lunette, resolution: 640, sensing: fast, horizon_steps: 150}
scenarios: {kind: random, n: 3, master_seed: 5, radius_mm: 60, step_radius_mm: 30}
controllers:
  - {name: pid_pbvs}
  - {name: mpc}
run: {workers: 1, baseline: pid_pbvs, bootstrap_samples: 200}
"""


@pytest.fixture
def tiny(tmp_path):
    path = tmp_path / "tiny.yaml"
    path.write_text(TINY)
    return path


@pytest.mark.parametrize("name", ["paper", "quick", "random", "robustness", "geometry",
                                  "calibrated_servoing", "ibvs_interaction"])
def test_shipped_configs_load(name):
    cfg = load_bench_config(CONFIGS / f"{name}.yaml")
    assert cfg.name == name and cfg.controllers
    assert runner.tasks(cfg)


def test_paper_config_is_the_paper():
    cfg = load_bench_config(CONFIGS / "paper.yaml")
    assert (cfg.env.resolution, cfg.env.sensing, cfg.env.preset) == (1920, "image", "lunette")
    scs = scenarios(cfg)
    assert len(scs) == 21 and scs[0].noise_scale == 0.0
    assert all(s.initial_offset_mm == (-300.0, -250.0) for s in scs)
    assert len({s.noise_seed for s in scs[1:]}) == 20


def test_set_overrides_are_yaml_scalars_never_code(tiny):
    cfg = load_bench_config(tiny, ["env.resolution=800", "scenarios.n=2", "run.baseline=mpc"])
    assert cfg.env.resolution == 800 and cfg.scenarios.n == 2 and cfg.run.baseline == "mpc"
    doc = apply_set({}, "name=__import__('os').system('true')")
    assert doc["name"] == "__import__('os').system('true')"  # a string, not evaluated


@pytest.mark.parametrize("override, message", [
    ("controllers.0.name=pidd", "controllers.0.name: unknown 'pidd'; choose one of"),
    ("env.pipe_diameter_mm=-3", "env.pipe_diameter_mm"),
    ("env.resolution=big", "env.resolution"),
    ("run.baseline=nobody", "run.baseline"),
    ("metrics.bandwidth=2",
     "metrics.bandwidth: unknown key; allowed: band_mm, dwell_s, steady_window_s, transient_s"),
    ("env.sensing=eyes", "env.sensing: Input should be 'image', 'fast' or 'none'"),
])
def test_bad_configs_name_the_field(tiny, override, message):
    with pytest.raises(ValueError, match=message.replace(".", r"\.").replace("(", r"\(")):
        load_bench_config(tiny, [override])


def test_bad_controller_config_names_the_field(tiny):
    with pytest.raises(ValueError, match=r"controllers\.1\.config\.horizon"):
        load_bench_config(tiny, ["controllers.1.config.horizon=1"])


def test_bench_cli_refuses_a_bad_config_before_running(tiny, tmp_path, capsys):
    assert main(["bench", str(tiny), "--set", "controllers.0.name=nope", "--store",
                 str(tmp_path / "s"), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "unknown 'nope'" in err and "pid_pbvs" in err
    assert not (tmp_path / "s").exists()


def _same_episodes(one: dict, two: dict) -> None:
    assert one.keys() == two.keys()
    for k in one:
        for name, arr in one[k]["arrays"].items():
            if name != "compute_s":
                np.testing.assert_array_equal(arr, two[k]["arrays"][name])


def test_results_do_not_depend_on_the_number_of_workers_or_the_backend(tiny, tmp_path, monkeypatch):
    # One in-process run, compared with two local workers and (where installed) two Ray workers.
    monkeypatch.setattr(runner, "IN_PROCESS_EPISODES", 0)  # a few episodes would run in-process
    cfg = load_bench_config(tiny)
    one = runner.run(cfg, tmp_path / "a", workers=1, progress=False)
    _same_episodes(one, runner.run(cfg, tmp_path / "b", workers=2, progress=False))
    pytest.importorskip("ray")
    two = {k: v for k, v in one.items() if k[2] in {s.id for s in scenarios(cfg)[:2]}}
    remote = runner.run(load_bench_config(tiny, ["scenarios.n=2"]), tmp_path / "ray", workers=2,
                        progress=False, backend="ray")
    _same_episodes(two, remote)


def test_resume_skips_finished_episodes_and_failures_are_kept(tiny, tmp_path, monkeypatch):
    cfg = load_bench_config(tiny)
    real = runner.run_episode
    calls = []

    def flaky(task):
        calls.append(task.key)
        if task.controller.key == "mpc" and task.scenario.id.endswith("0001"):
            return {"ok": False, "traceback": "Traceback...\nRuntimeError: boom"}
        return real(task)

    monkeypatch.setattr(runner, "run_episode", flaky)
    res = runner.run(cfg, tmp_path, workers=1, progress=False)
    assert len(calls) == 6 and sum(not r["ok"] for r in res.values()) == 1
    assert "boom" in next(r for r in res.values() if not r["ok"])["traceback"]
    calls.clear()
    again = runner.run(cfg, tmp_path, workers=1, progress=False)
    assert calls == [] and again.keys() == res.keys()
    assert not list(tmp_path.rglob("*.tmp*"))  # nothing half-written


def test_bench_writes_every_output(tiny, tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["bench", str(tiny), "--store", str(tmp_path / "s"), "--out", str(out),
                 "--no-progress"]) == 0
    for name in ("episodes.csv", "summary.csv", "summary.md", "trajectories.npz", "run.json",
                 "fig7_pid_pbvs.png", "overlay.png", "boxplots.png"):
        assert (out / name).is_file(), name
    header = (out / "episodes.csv").read_text().splitlines()[0].split(",")
    for col in ("controller", "scenario", "training_seed", "success", "settling_time_s",
                "recovery_time_s", "steady_state_error_mm", "overshoot_mm", "oracle_ratio",
                "invalid_frames", "compute_ms_median"):
        assert col in header
    with np.load(out / "trajectories.npz") as z:
        key = "pid_pbvs/random-0000/0/"
        assert z[key + "true_centre_mm"].shape == (150, 2)
        assert z[key + "segments_s"][0] == 0.0
    record = json.loads((out / "run.json").read_text())
    assert record["config"]["name"] == "tiny" and "scenario_hash" in record
    assert "pid_pbvs" in capsys.readouterr().out
    # Rerunning regenerates the same tables (compute-time columns aside).
    first = (out / "episodes.csv").read_text()
    main(["bench", str(tiny), "--store", str(tmp_path / "s2"), "--out", str(out), "--no-progress"])
    assert _strip_timing(first) == _strip_timing((out / "episodes.csv").read_text())
    assert main(["compare", str(out), str(out)]) == 0


def test_sweeps_run_every_variant_on_the_same_scenarios(tiny, tmp_path):
    doc = tiny.read_text() + """
variants:
  - {label: nominal}
  - {label: dropped, faults: [{kind: dropped_frames, probability: 0.3, seed: 2}]}
  - {label: backlash, env: {lunette: {backlash_mm: 0.5}}}
"""
    tiny.write_text(doc)
    cfg = load_bench_config(tiny, ["scenarios.n=1"])
    tasks = runner.tasks(cfg)
    assert len(tasks) == 3 * 2
    assert len({t.scenario.initial_offset_mm for t in tasks}) == 1
    out = tmp_path / "out"
    assert main(["bench", str(tiny), "--set", "scenarios.n=1", "--store", str(tmp_path / "s"),
                 "--out", str(out), "--no-progress"]) == 0
    assert (out / "sweep.png").is_file()
    rows = (out / "episodes.csv").read_text().splitlines()
    assert len(rows) == 1 + 6 and any(r.startswith("dropped,") for r in rows)


def _strip_timing(text):
    rows = [line.split(",") for line in text.splitlines()]
    drop = {i for i, c in enumerate(rows[0]) if c.startswith("compute_ms")}
    return [[c for i, c in enumerate(r) if i not in drop] for r in rows]


PAPER = Path(__file__).resolve().parents[1] / "results" / "paper"


@pytest.mark.skipif(not (PAPER / "trajectories.npz").is_file(), reason="results/paper not generated")
@pytest.mark.parametrize("controller, scenario, seed", [
    # the noiseless 1920 px episode is the slowest (about 30 s); MPC's and PPO's keep the default run's check
    pytest.param("pid_pbvs", "paper-noiseless", 0, marks=pytest.mark.slow),
    ("mpc", "paper-noisy-03", 0),
    ("ppo", "paper-noisy-03", 1)])
def test_committed_paper_results_regenerate(controller, scenario, seed):
    """Episodes of the committed results/paper, rerun: the same trajectories within the stated
    tolerances (benchmarks/analysis/tolerances.py: 0.05 mm, one step either side)."""
    cfg = load_bench_config(CONFIGS / "paper.yaml")
    task = next(t for t in runner.tasks(cfg)
                if t.key[1:] == (controller, scenario, seed))
    res = runner.run_episode(task)
    assert res["ok"], res.get("traceback")
    with np.load(PAPER / "trajectories.npz") as z:
        want = {n: z[f"{controller}/{scenario}/{seed}/{n}"]
                for n in ("t_s", "true_centre_mm", "measured_centre_mm", "command_mm_s", "valid")}
    deviations = compare_trajectories(res["arrays"], want, f"{controller}/{scenario}/{seed}")
    assert all(d.ok for d in deviations), format_deviations(deviations)


def test_trajectories_first_keeps_one_scenario_and_the_same_hash(tiny, tmp_path):
    cfg = load_bench_config(tiny, ["scenarios.n=2"])
    lean = load_bench_config(tiny, ["scenarios.n=2", "run.trajectories=first"])
    assert cfg.config_hash == lean.config_hash  # an output option: the store is shared
    assert main(["bench", str(tiny), "--set", "scenarios.n=2", "--set", "run.trajectories=first",
                 "--store", str(tmp_path / "s"), "--out", str(tmp_path / "o"), "--no-progress"]) == 0
    with np.load(tmp_path / "o" / "trajectories.npz") as z:
        assert {n.split("/")[1] for n in z.files} == {"random-0000"}
    assert len((tmp_path / "o" / "episodes.csv").read_text().splitlines()) == 1 + 4


QUICK = Path(__file__).resolve().parents[1] / "results" / "quick"


def _check_against_committed(config: str, out: Path, committed: Path) -> None:
    """episodes.csv against the committed one, cell by cell within the stated tolerances, and to
    the bit where this machine's numerics (BLAS kernels, CPU, torch) are those that made it."""
    deviations = compare_episode_rows(_rows(out / "episodes.csv"), _rows(committed / "episodes.csv"),
                                      **bench_tolerance_context(CONFIGS / config))
    assert all(d.ok for d in deviations), format_deviations(deviations)
    made_on = json.loads((committed / "run.json").read_text()).get("numerics")
    assert made_on, f"{committed}/run.json records no numerics"
    if not numerics_differences(made_on, numerics()):
        assert _strip_timing((out / "episodes.csv").read_text()) == _strip_timing(
            (committed / "episodes.csv").read_text())


def _rows(path: Path) -> list[dict]:
    with path.open(newline="") as f:
        return list(csv.DictReader(f))


@pytest.mark.skipif(not (QUICK / "episodes.csv").is_file(), reason="results/quick not generated")
def test_the_quick_bench_regenerates_its_committed_cells(tmp_path):
    """``pipealign bench configs/quick.yaml`` from an empty store: the committed episodes.csv,
    cell for cell within the stated tolerances (compute times aside); on the machine and BLAS
    kernel that made it, to the bit."""
    out = tmp_path / "o"
    assert main(["bench", str(CONFIGS / "quick.yaml"), "--store", str(tmp_path / "s"),
                 "--out", str(out), "--no-progress"]) == 0
    _check_against_committed("quick.yaml", out, QUICK)


@pytest.mark.slow
def test_the_paper_bench_regenerates_every_committed_cell(tmp_path):
    """``pipealign bench configs/paper.yaml`` from an empty store (147 episodes at 1920 px,
    about 2 minutes on 2 cores): the committed episodes.csv, cell for cell within the stated
    tolerances (compute times aside)."""
    out = tmp_path / "o"
    assert main(["bench", str(CONFIGS / "paper.yaml"), "--store", str(tmp_path / "s"),
                 "--out", str(out), "--no-progress"]) == 0
    _check_against_committed("paper.yaml", out, PAPER)


def test_a_few_episodes_of_own_controllers_run_in_process_and_a_plugins_in_workers():
    """The pool's start costs more than a few episodes: they run here; another's controller
    (a plugin's spec) always runs in workers, where a hang is stopped."""
    cfg = load_bench_config(Path(__file__).resolve().parents[1] / "configs" / "quick.yaml")
    todo = runner.tasks(cfg)
    assert len(todo) <= runner.IN_PROCESS_EPISODES and runner._few_own(todo)
    assert not runner._few_own(todo * 2)  # too many
    from pipealign.controllers.registry import LOADED

    LOADED.add("pid_pbvs")  # as if a plugin's spec had registered the name
    try:
        assert not runner._few_own(todo)
    finally:
        LOADED.discard("pid_pbvs")
