"""The verbs a newcomer looks for first: --version, grouped help, list, bench --dry-run, report
(a results folder rebuilt from the store, running nothing), and strict JSON on every --json."""

import json
from pathlib import Path

import pytest

import pipealign
from pipealign.benchmarks.running import runner
from pipealign.benchmarks.spec.config import load_bench_config
from pipealign.cli import main

CONFIGS = Path(__file__).resolve().parents[1] / "configs"

TINY = """
name: tiny
env: {preset: lunette, resolution: 640, sensing: fast, horizon_steps: 150}
scenarios: {kind: random, n: 3, master_seed: 5, radius_mm: 60, step_radius_mm: 30}
controllers:
  - {name: pid_pbvs}
  - {name: mpc}
  - {name: time_optimal_oracle}
run: {workers: 1, baseline: pid_pbvs, bootstrap_samples: 200}
"""


def strict(text: str):
    """Parse ``text`` as JSON, refusing NaN and Infinity (as jq and browsers do)."""
    def refuse(name):
        raise ValueError(f"not strict JSON: {name}")
    return json.loads(text, parse_constant=refuse)


@pytest.fixture
def tiny(tmp_path):
    path = tmp_path / "tiny.yaml"
    path.write_text(TINY)
    return path


def test_version_and_grouped_help(capsys):
    with pytest.raises(SystemExit):
        main(["--version"])
    assert capsys.readouterr().out.strip() == f"pipealign {pipealign.__version__}"
    from importlib.metadata import version

    assert version("pipealign") == pipealign.__version__  # one version, written once
    with pytest.raises(SystemExit):
        main(["--help"])
    out = capsys.readouterr().out
    groups = ["run and compare:", "your controller:", "tune and train:", "sensing and calibration:",
              "the seed's protocol:", "performance:"]
    assert [out.index(g) for g in groups] == sorted(out.index(g) for g in groups)
    for verb in ("bench", "report", "list", "reproduce", "tune", "train", "render", "measure",
                 "calibrate", "table1", "accuracy", "serve", "replay", "perf", "compare", "index",
                 "check", "evaluate", "leaderboard"):
        assert f"\n  {verb} " in out, verb


def test_list_shows_controllers_with_their_fields_and_configs_with_their_purpose(capsys):
    assert main(["list", "--json", "--configs", str(CONFIGS)]) == 0
    doc = strict(capsys.readouterr().out)
    pid = next(c for c in doc["controllers"] if c["name"] == "pid_pbvs")
    kp = next(f for f in pid["fields"] if f["field"] == "kp")
    assert kp["default"] == 6.0 and kp["type"] == "float" and "mm/s per mm" in kp["description"]
    oracle = next(c for c in doc["controllers"] if c["name"] == "time_optimal_oracle")
    assert oracle["uses_ground_truth"] and not pid["uses_ground_truth"]
    configs = {Path(c["config"]).name: c for c in doc["configs"]}
    assert configs["quick.yaml"]["purpose"].startswith("A small config for smoke tests")
    assert configs["ppo.yaml"]["kind"] == "train" and configs["tune.yaml"]["kind"] == "tune"
    assert configs["suite.yaml"]["kind"] == "bench"
    assert main(["list", "controllers"]) == 0
    text = capsys.readouterr().out
    assert "kp: float, default 6.0" in text and "configs" not in text.split("\n")[0]


def test_dry_run_counts_what_would_run_and_runs_nothing(tiny, tmp_path, capsys):
    store = tmp_path / "store"
    assert main(["bench", str(tiny), "--dry-run", "--json", "--store", str(store)]) == 0
    plan = strict(capsys.readouterr().out)
    assert plan["episodes"] == 9 and plan["to_run"] == 9 and plan["stored"] == 0
    assert {(c["controller"], c["episodes"]) for c in plan["cells"]} == {
        ("pid_pbvs", 3), ("mpc", 3), ("time_optimal_oracle", 3)}
    assert 0 < plan["expected_s"] < 60
    assert not store.exists() and not (tmp_path / "results").exists()
    runner.run(load_bench_config(tiny, ["scenarios.n=1"]), store, progress=False)  # another hash
    cfg = load_bench_config(tiny)
    runner.run(cfg.model_copy(), store, progress=False)
    assert main(["bench", str(tiny), "--dry-run", "--store", str(store)]) == 0
    text = capsys.readouterr().out
    assert "in the store: 9 reusable; to run: 0" in text and "episodes.csv (9 rows)" in text
    suite = load_bench_config(CONFIGS / "suite.yaml")
    assert main(["bench", str(CONFIGS / "suite.yaml"), "--dry-run", "--json"]) == 0
    plan = strict(capsys.readouterr().out)
    assert plan["episodes"] == len(runner.tasks(suite)) and plan["tasks"] == len(suite.variants)


def test_a_bad_config_is_refused_by_the_dry_run_naming_the_field(tiny, capsys):
    assert main(["bench", str(tiny), "--dry-run", "--set", "scenarios.n=-1"]) == 2
    assert "scenarios.n" in capsys.readouterr().err


def test_report_rebuilds_a_folder_from_the_store_to_the_byte(tiny, tmp_path, capsys):
    store, out = tmp_path / "store", tmp_path / "out"
    assert main(["bench", str(tiny), "--store", str(store), "--out", str(out), "--no-progress"]) == 0
    written = {p.name: p.read_bytes() for p in out.iterdir() if p.suffix in (".csv", ".md", ".npz")}
    for name in ("summary.csv", "summary.md", "aggregate.csv", "episodes.csv"):
        (out / name).unlink()
    capsys.readouterr()

    def no_episode(task):
        raise AssertionError("report ran an episode")

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(runner, "run_episode", no_episode)
        assert main(["report", str(out), "--store", str(store)]) == 0
    assert "from 9 stored episodes" in capsys.readouterr().out
    again = {p.name: p.read_bytes() for p in out.iterdir() if p.suffix in (".csv", ".md", ".npz")}
    assert again == written
    record = strict((out / "run.json").read_text())
    assert record["report_rebuilt"]["command_line"][:2] == ["pipealign", "report"]
    other = tmp_path / "other"
    assert main(["report", str(out), "--store", str(store), "--out", str(other)]) == 0
    assert (other / "summary.csv").read_bytes() == written["summary.csv"]


def test_report_names_what_is_missing(tiny, tmp_path, capsys):
    assert main(["report", str(tmp_path)]) == 2
    assert "no run.json" in capsys.readouterr().err
    for text, message in (("[1, 2]", "no config object"), ("{not json", "not JSON"),
                          ('{"config": {"name": "x"}, "config_hash": "a", "scenario_hash": "b"}',
                           "config.controllers")):
        (tmp_path / "run.json").write_text(text)
        assert main(["report", str(tmp_path)]) == 2
        err = capsys.readouterr().err
        assert message in err and "Traceback" not in err and len(err.splitlines()) == 1, err
    store, out = tmp_path / "store", tmp_path / "out"
    assert main(["bench", str(tiny), "--store", str(store), "--out", str(out), "--no-progress"]) == 0
    record = json.loads((out / "run.json").read_text())
    (out / "run.json").write_text(json.dumps({**record, "config_hash": "0123456789abcdef"}))
    capsys.readouterr()
    assert main(["report", str(out), "--store", str(store)]) == 2
    assert "another version's episodes" in capsys.readouterr().err
    (out / "run.json").write_text(json.dumps({**record, "scenario_hash": "0123456789abcdef"}))
    assert main(["report", str(out), "--store", str(store)]) == 2
    assert "draws other scenarios" in capsys.readouterr().err
    (out / "run.json").write_text(json.dumps(record))
    victim = next(store.rglob("*.npz"))
    victim.unlink()
    capsys.readouterr()
    assert main(["report", str(out), "--store", str(store)]) == 2
    err = capsys.readouterr().err
    assert "1 of 9 episodes" in err and "pipealign bench" in err and "Traceback" not in err


def test_every_json_output_is_strict(capsys):
    """accuracy under a truth lens has no target (NaN inside): printed as null, with the reason."""
    assert main(["accuracy", "--frames", "2", "--json", "--truth-lens", "perturbed:3"]) == 0
    doc = strict(capsys.readouterr().out)
    assert doc["640x640"]["target_centre_rms_mm"] is None
    assert "lens the sensor does not assume" in doc["640x640"]["target_reason"]
    assert main(["measure", "/nonexistent.png", "--json"]) == 2  # an error is a line, not JSON
    assert capsys.readouterr().out == ""


def test_options_that_would_be_ignored_are_refused(tiny, tmp_path, capsys):
    assert main(["bench", str(tiny), "--json", "--store", str(tmp_path / "s")]) == 2
    assert "only with --dry-run" in capsys.readouterr().err
    assert not (tmp_path / "s").exists()
    assert main(["list", "configs", "--configs", str(tmp_path / "none")]) == 2
    assert "no configs" in capsys.readouterr().err


def test_compare_labels_each_cell_with_its_task(tmp_path, capsys):
    for name, score in (("a", "0.5"), ("b", "0.7")):
        (tmp_path / name).mkdir()
        (tmp_path / name / "summary.csv").write_text(
            f"task,controller,score\nnominal,pid,{score}\nramp,pid,0.9\n")
    assert main(["compare", str(tmp_path / "a"), str(tmp_path / "b"), "--metric", "score"]) == 0
    out = capsys.readouterr().out
    assert "| task | controller | a | b |" in out
    assert "| nominal | pid | 0.5 | 0.7 |" in out and "| ramp | pid | 0.9 | 0.9 |" in out
