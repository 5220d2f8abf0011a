"""pipealign tune (benchmarks/jobs/tune.py): tiny studies on a short horizon with fast sensing."""

import csv
from pathlib import Path

import optuna
import pytest
import yaml

from pipealign.benchmarks.jobs import tune as T
from pipealign.benchmarks.spec.config import load_bench_config
from pipealign.cli import main
from pipealign.controllers import REGISTRY

TINY = """
name: tinytune
env: {preset: lunette, resolution: 640, sensing: fast, horizon_steps: 150}
scenarios: {kind: random, n: 1, master_seed: 5, radius_mm: 60, step_radius_mm: 30}
controllers:
  - {name: pid_pbvs}
tuning: {master_seed: 6, scenarios: 2, batch: 1, trials: 3, radius_mm: 60, step_radius_mm: 30,
         startup_trials: 2, pruner_startup_trials: 1, sampler_seed: 3}
run: {workers: 1, baseline: pid_pbvs, bootstrap_samples: 200}
"""


@pytest.fixture
def folder(tmp_path):
    (tmp_path / "tinytune.yaml").write_text(TINY)
    return tmp_path


def study(folder, store, trials=None, out="tuned/pid_pbvs.yaml"):
    cfg = load_bench_config(folder / "tinytune.yaml")
    return T.tune(cfg, "pid_pbvs", folder / store, folder / out, trials=trials, progress=False,
                  config_folder=folder)


def trials_of(folder, store):
    name = T.study_name(load_bench_config(folder / "tinytune.yaml"), "pid_pbvs")
    s = optuna.load_study(study_name=name, storage=f"sqlite:///{folder / store / (name + '.db')}")
    return [(t.number, t.state.name, t.params, t.value) for t in s.get_trials()
            if t.state.name != "FAIL"]


def test_a_tiny_study_is_deterministic_and_writes_its_provenance(folder):
    a = study(folder, "a", out="a.yaml")
    b = study(folder, "b", out="b.yaml")
    assert trials_of(folder, "a") == trials_of(folder, "b")
    assert a["params"] == b["params"] and a["study"]["best_value"] == b["study"]["best_value"]
    doc = yaml.safe_load((folder / "a.yaml").read_text())
    assert doc["controller"] == "pid_pbvs" and doc["params"]["gains"] == "manual"
    s = doc["study"]
    assert s["trials"] == 3 and s["trials_complete"] + s["trials_pruned"] == 3
    assert s["episode_budget"] == 3 * 2 and s["sampler_seed"] == 3
    assert s["tuning_split"]["master_seed"] == 6 and s["tuning_split"]["evaluation_master_seed"] == 5
    assert 0 <= s["best_value"] <= 1 and s["best_value"] >= max(
        v for _, state, _, v in trials_of(folder, "a") if state == "COMPLETE")
    assert len(s["git_commit"]) == 40 and isinstance(s["git_dirty"], bool)
    assert doc["search"]["structure"] in ("P", "PI", "PID")
    REGISTRY["pid_pbvs"].Config(**doc["params"])  # what a benchmark reads is a valid Config


def test_a_study_resumes_as_if_never_interrupted(folder):
    study(folder, "whole", trials=3, out="whole.yaml")
    study(folder, "cut", trials=2, out="cut.yaml")
    # A killed run leaves a trial running: the resume marks it failed and runs it again.
    name = T.study_name(load_bench_config(folder / "tinytune.yaml"), "pid_pbvs")
    optuna.load_study(study_name=name, storage=f"sqlite:///{folder / 'cut' / (name + '.db')}").ask()
    resumed = study(folder, "cut", trials=3, out="cut.yaml")
    assert [t[1:] for t in trials_of(folder, "cut")] == [t[1:] for t in trials_of(folder, "whole")]
    assert resumed["study"]["trials_failed"] == 1
    assert resumed["params"] == yaml.safe_load((folder / "whole.yaml").read_text())["params"]


def test_the_tuning_split_must_not_share_an_evaluation_seed(folder):
    with pytest.raises(ValueError, match="tuning.master_seed: must differ"):
        load_bench_config(folder / "tinytune.yaml", ["tuning.master_seed=5"])
    # Another benchmark config beside it evaluates on seed 6: tuning there is refused too.
    (folder / "other.yaml").write_text(TINY.replace("tuning: {master_seed: 6", "tuning: {master_seed: 9")
                                       .replace("n: 1, master_seed: 5", "n: 1, master_seed: 6"))
    with pytest.raises(ValueError, match=r"tuning.master_seed: 6 .* other.yaml"):
        study(folder, "s")
    assert main(["tune", str(folder / "tinytune.yaml"), "--controller", "pid_pbvs",
                 "--store", str(folder / "s"), "--no-progress"]) == 2
    with pytest.raises(ValueError, match="tuning: the config has no tuning split"):
        T.check_split(load_bench_config(folder / "tinytune.yaml", ["tuning=null"]), None)
    with pytest.raises(ValueError, match="--controller: 'time_optimal_oracle' declares no"):
        T.tunable("time_optimal_oracle")


@pytest.mark.parametrize("name", ["pid_pbvs", "ibvs", "mpc"])
def test_search_spaces_give_valid_configs(name):
    cls = REGISTRY[name].Config
    s = optuna.create_study(sampler=optuna.samplers.RandomSampler(seed=1))
    seen = set()
    for _ in range(30):
        config = cls.suggest(s.ask())
        assert isinstance(config, cls)
        seen.add(config.model_dump_json())
    assert len(seen) == 30  # the space is searched, not a constant
    if name == "pid_pbvs":  # each structure is what it says
        p = cls.suggest(optuna.trial.FixedTrial({"structure": "P", "kp": 5.0}))
        assert (p.kp, p.ki, p.kd) == (5.0, 0.0, 0.0)
        pid = cls.suggest(optuna.trial.FixedTrial({"structure": "PID", "kp": 5.0, "ki": 1.0,
                                                   "kd": 0.01, "derivative_filter_s": 0.02}))
        assert (pid.ki, pid.kd, pid.derivative_filter_s) == (1.0, 0.01, 0.02)


def test_a_benchmark_names_the_tuned_parameters_beside_the_designed(folder):
    tuned = folder / "tuned"
    tuned.mkdir()
    (tuned / "pid_pbvs.yaml").write_text(yaml.safe_dump(
        {"controller": "pid_pbvs", "params": {"gains": "manual", "kp": 9.0}, "study": {}}))
    path = folder / "tinytune.yaml"
    path.write_text(TINY.replace("  - {name: pid_pbvs}\n", "  - {name: pid_pbvs}\n"
                                 "  - {name: pid_pbvs, params: tuned, config: {hold_steps: 3}}\n"))
    cfg = load_bench_config(path)
    designed, tuned_spec = cfg.controllers
    assert tuned_spec.key == "pid_pbvs.tuned" and tuned_spec.tuned_from == "tuned/pid_pbvs.yaml"
    assert tuned_spec.typed_configs()[0][1].kp == 9.0 and tuned_spec.typed_configs()[0][1].hold_steps == 3
    assert "params" not in cfg.record()["controllers"][0]  # a designed row records as before
    assert main(["bench", str(path), "--store", str(folder / "s"), "--out", str(folder / "out"),
                 "--no-progress"]) == 0
    with (folder / "out" / "summary.csv").open() as f:
        rows = {r["controller"]: r for r in csv.DictReader(f)}
    assert set(rows) == {"pid_pbvs", "pid_pbvs.tuned"}
    with (folder / "out" / "episodes.csv").open() as f:
        iae = {r["controller"]: float(r["iae_mm_s"]) for r in csv.DictReader(f)}
    assert iae["pid_pbvs"] != iae["pid_pbvs.tuned"]  # other gains, another trajectory
    # The tuned file enters the hash: other parameters, another store.
    (tuned / "pid_pbvs.yaml").write_text(yaml.safe_dump({"controller": "pid_pbvs",
                                                         "params": {"gains": "manual", "kp": 4.0}}))
    assert load_bench_config(path).config_hash != cfg.config_hash


def test_tuned_rows_name_their_errors(folder):
    path = folder / "tinytune.yaml"
    path.write_text(TINY.replace("  - {name: pid_pbvs}\n", "  - {name: pid_pbvs, params: tuned}\n"))
    with pytest.raises(ValueError, match=r"controllers.0.params: tuned, but there is no .*pid_pbvs.yaml"):
        load_bench_config(path)
    (folder / "tuned").mkdir()
    (folder / "tuned" / "pid_pbvs.yaml").write_text("controller: ibvs\nparams: {}\n")
    with pytest.raises(ValueError, match="controllers.0.params: .* not pipealign tune's output"):
        load_bench_config(path)
    path.write_text(TINY.replace("  - {name: pid_pbvs}\n",
                                 "  - {name: pid_pbvs, params: tuned, tuned_from: x.yaml}\n"))
    with pytest.raises(ValueError, match="controllers.0.tuned_from: set by the loader"):
        load_bench_config(path)


@pytest.mark.slow
def test_the_study_is_the_same_with_two_workers(folder):
    cfg = load_bench_config(folder / "tinytune.yaml")
    one = T.tune(cfg, "pid_pbvs", folder / "one", folder / "one.yaml", workers=1, progress=False)
    two = T.tune(cfg, "pid_pbvs", folder / "two", folder / "two.yaml", workers=2, progress=False)
    assert one["params"] == two["params"] and one["search"] == two["search"]
    assert Path(folder / "two.yaml").is_file()


def test_a_steps_budget_is_spent_in_executed_steps_pruned_trials_at_their_cost(folder):
    """``budget: steps``: trials run until the executed env steps reach trials x a full trial's
    steps; a pruned trial counts what it ran, so pruning buys more trials, never more steps."""
    text = (folder / "tinytune.yaml").read_text().replace("trials: 3,", "trials: 4, budget: steps,")
    (folder / "steps.yaml").write_text(text.replace("name: tinytune", "name: steps"))
    cfg = load_bench_config(folder / "steps.yaml")
    assert T.study_name(cfg, "pid_pbvs") != T.study_name(load_bench_config(folder / "tinytune.yaml"),
                                                       "pid_pbvs")
    doc = T.tune(cfg, "pid_pbvs", folder / "s", folder / "steps_out.yaml", progress=False,
                 config_folder=folder)["study"]
    full = 2 * 150  # a full trial: 2 scenarios x 150 steps
    assert doc["budget"] == "steps" and doc["steps_budget"] == 4 * full
    assert doc["steps_budget"] <= doc["steps_run"] < doc["steps_budget"] + full
    name = T.study_name(cfg, "pid_pbvs")
    s = optuna.load_study(study_name=name, storage=f"sqlite:///{folder / 's' / (name + '.db')}")
    done = [t for t in s.get_trials() if t.state.name in ("COMPLETE", "PRUNED")]
    assert sum(t.user_attrs["steps"] for t in done) == doc["steps_run"]
    assert all(t.user_attrs["steps"] <= full for t in done) and len(done) >= 4
    # Without the last trial the budget was not yet spent: the study stopped as soon as it was.
    assert sum(t.user_attrs["steps"] for t in done[:-1]) < doc["steps_budget"]
    # The old default stays a cap on trials, its studies' names unchanged.
    old = study(folder, "cap", out="cap.yaml")["study"]
    assert "budget" not in old and old["trials_complete"] + old["trials_pruned"] == 3


def test_the_objective_weighs_every_task_the_same():
    # A pooled IQM would trim the hard task's four zeros away and read 1.0.
    rows = [{"variant": "easy", "score": 1.0}] * 12 + [{"variant": "hard", "score": 0.0}] * 4
    assert T.aggregate_score(rows, "iqm") == pytest.approx(0.5)
    assert T.aggregate_score(rows + [{"variant": "hard", "score": float("nan")}], "mean") == 0.5
    assert T.aggregate_score([], "iqm") == 0.0


def test_a_plugin_is_tuned_by_its_spec_and_written_under_its_name(folder):
    spec = f"{Path(__file__).resolve().parents[1]}/examples/leadlag_controller.py:LeadLag"
    cfg = load_bench_config(folder / "tinytune.yaml")
    assert main(["tune", str(folder / "tinytune.yaml"), "--controller", spec, "--trials", "2",
                 "--store", str(folder / "st"), "--no-progress"]) == 0
    doc = yaml.safe_load((folder / "tuned" / "leadlag.yaml").read_text())
    assert doc["controller"] == spec and set(doc["params"]) <= {"k", "zero", "pole"}
    assert T.study_name(cfg, spec).startswith("tinytune-leadlag-")  # no path in a file name
