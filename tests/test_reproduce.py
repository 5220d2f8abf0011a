"""Reproducible anywhere: the tolerances a regeneration is held to, the manifest of committed
artefacts, their staleness, and a regeneration under another BLAS kernel."""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from pipealign.benchmarks.analysis import tolerances as T
from pipealign.benchmarks.jobs import reproduce as R
from pipealign.cli import main

ROOT = Path(__file__).resolve().parents[1]

ROW = {"variant": "base", "controller": "mpc", "scenario": "random-0000", "training_seed": "0",
       "success": "True", "failed": "False", "failure": "", "settling_time_s": "2.400000",
       "recovery_time_s": "2.100000", "steady_state_error_mm": "0.010000", "iae_mm_s": "500.0",
       "oracle_settling_s": "2.160000", "oracle_recovery_s": "1.890000",
       "score": "0.900000", "oracle_ratio": "1.111111", "invalid_frames": "0",
       "compute_ms_median": "0.31"}


def _compare(**changes):
    got = {**ROW, **changes}
    return T.compare_episode_rows([got], [ROW], 0.02, {("base", "random-0000"): [5.0, 5.0]})


@pytest.mark.parametrize("changes, ok", [
    ({"settling_time_s": "2.420000"}, True),            # one period
    ({"settling_time_s": "2.440000"}, False),           # two
    ({"steady_state_error_mm": "0.059"}, True),          # 0.049 mm
    ({"steady_state_error_mm": "0.061"}, False),         # 0.051 mm
    ({"iae_mm_s": "504.9"}, True), ({"iae_mm_s": "506"}, False),
    ({"score": "0.909"}, True), ({"score": "0.93"}, False),
    ({"invalid_frames": "1"}, False),
    ({"compute_ms_median": "9.0"}, True),               # wall-clock: never compared
])
def test_each_column_is_held_to_its_stated_tolerance(changes, ok):
    deviations = _compare(**changes)
    assert all(d.ok for d in deviations) == ok and (ok or deviations)


def test_a_ratio_may_move_as_far_as_its_times_do_and_no_further():
    # 0.05 s settling against a 0.03 s bound: one 0.01 s period moves the ratio by a fifth.
    row = {**ROW, "settling_time_s": "0.050000", "oracle_settling_s": "0.030000",
           "oracle_ratio": "1.666667", "score": "0.750000"}  # (0.6 + 0.9) / 2
    got = {**row, "settling_time_s": "0.060000", "oracle_ratio": "2.000000", "score": "0.700000"}
    devs = T.compare_episode_rows([got], [row], 0.01, {})
    assert {d.column for d in devs} == {"settling_time_s", "oracle_ratio", "score"}
    assert all(d.ok for d in devs)
    # The same times and another ratio: a real difference, whatever a period would allow.
    wrong = {**row, "oracle_ratio": "2.000000"}
    assert not any(d.ok for d in T.compare_episode_rows([wrong], [row], 0.01, {}))
    # A tracking task's score is a share: 0.01.
    tracked = T.compare_episode_rows([{**ROW, "score": "0.95"}], [ROW], 0.02, {}, {"base"})
    assert not all(d.ok for d in tracked)


def test_a_censored_cell_is_excused_only_in_times_and_ratios():
    bounds = {("base", "random-0000"): [5.0, 5.0]}
    censored = {**ROW, "success": "False", "recovery_time_s": "nan", "iae_mm_s": "nan"}
    devs = T.compare_episode_rows([censored], [{**ROW, "recovery_time_s": "4.990000"}], 0.02, bounds)
    assert {d.column for d in devs if not d.ok} == {"iae_mm_s"}


def test_a_row_twice_in_a_table_is_a_deviation():
    devs = T.compare_episode_rows([ROW, ROW], [ROW], 0.02)
    assert [(d.column, d.got, d.ok) for d in devs] == [("(row)", "twice", False)]


def test_a_success_flag_may_flip_only_where_a_time_sits_on_its_boundary():
    # Settled 4.99 s into a segment that allows 5.0 s: one more period censors it.
    near = T.compare_episode_rows(
        [{**ROW, "success": "False", "recovery_time_s": "nan", "score": "0.000000"}],
        [{**ROW, "recovery_time_s": "4.990000"}], 0.02, {("base", "random-0000"): [5.0, 5.0]})
    assert near and all(d.ok for d in near)
    far = _compare(success="False", recovery_time_s="nan")
    assert {d.column for d in far if not d.ok} == {"success", "recovery_time_s"}
    assert not all(d.ok for d in _compare(failed="True"))  # a crash is never a boundary case


def test_a_failure_names_the_cell_both_values_and_the_tolerance():
    text = T.format_deviations(_compare(steady_state_error_mm="0.2"))
    assert "base/mpc/random-0000/0 steady_state_error_mm: 0.2 against 0.010000 committed" in text
    assert "BEYOND 0.05" in text and "1 cells beyond tolerance" in text


def test_a_missing_row_is_beyond_any_tolerance():
    devs = T.compare_episode_rows([], [ROW], 0.02)
    assert [(d.column, d.ok) for d in devs] == [("(row)", False)]


def test_trajectories_compare_as_a_tube_one_step_wide():
    t = np.arange(1, 101) * 0.02
    x = np.stack([np.minimum(100 * t, 50.0), np.zeros_like(t)], axis=1)  # at 100 mm/s, then held
    want = {"t_s": t, "true_centre_mm": x, "valid": np.ones(100, bool)}
    shifted = {**want, "true_centre_mm": np.concatenate([x[:1], x[:-1]])}  # one frame late
    assert all(d.ok for d in T.compare_trajectories(shifted, want, "e"))
    off = {**want, "true_centre_mm": x + 0.1}
    assert not all(d.ok for d in T.compare_trajectories(off, want, "e"))
    lost = {**want, "valid": np.concatenate([[False], np.ones(99, bool)])}  # validity: exact
    assert [(d.column, d.ok) for d in T.compare_trajectories(lost, want, "e")] == [("valid", False)]
    gap = want["true_centre_mm"].copy()
    gap[50] = np.nan
    nan_want = {**want, "true_centre_mm": gap}
    late_gap = {**want, "true_centre_mm": np.concatenate([gap[:1], gap[:-1]])}  # a NaN a frame late
    assert all(d.ok for d in T.compare_trajectories(late_gap, nan_want, "e"))


def test_calibration_tolerances_go_by_the_unit_of_the_field():
    want = {"trials": 40, "err_camera_pitch_deg": {"median": -0.00029424},
            "cal_diameter_error_mm": {"median": 0.11}, "rms_px": 0.13222}
    close = {"trials": 40, "err_camera_pitch_deg": {"median": -0.000294231},
             "cal_diameter_error_mm": {"median": 0.11005}, "rms_px": 0.13223}
    assert all(d.ok for d in T.compare_calibration(close, want, "t"))
    assert not all(d.ok for d in T.compare_calibration({**close, "trials": 39}, want, "t"))
    far = {**close, "err_camera_pitch_deg": {"median": 0.001}}
    assert [d.column for d in T.compare_calibration(far, want, "t") if not d.ok] == ["median"]
    # Dimensionless least-squares outputs relatively; a share of trials within 2 sd by 2 of 40.
    lens = {"est_lens_scale": 1.000123, "lens_scale_error": {"median": 8.3697e-05},
            "within_2sd": {"camera_roll": 0.275}}
    near = {"est_lens_scale": 1.0001235, "lens_scale_error": {"median": 8.36970001e-05},
            "within_2sd": {"camera_roll": 0.3}}
    assert all(d.ok for d in T.compare_calibration(near, lens, "t"))
    assert not all(d.ok for d in T.compare_calibration({**near, "est_lens_scale": 1.001}, lens, "t"))


# -- the manifest -------------------------------------------------------------------------

MANIFEST = R.load_manifest()


def test_every_committed_artefact_is_in_the_manifest_once():
    names = [a.name for a in MANIFEST.artefacts]
    assert len(names) == len(set(names))
    paths = [a.path for a in MANIFEST.artefacts]
    tracked = _git("ls-files", "results", "configs/tuned").splitlines()
    assert tracked, "git ls-files found nothing"
    orphans = [f for f in tracked if f != "results/manifest.yaml"
               and not any(f == p or f.startswith(p.rstrip("/") + "/") for p in paths)]
    assert not orphans, f"committed but in no artefact of results/manifest.yaml: {orphans[:10]}"
    for a in MANIFEST.artefacts:
        assert (ROOT / a.path).exists(), a.path
        assert not a.provenance or R._glob(a.provenance[0]), f"{a.name}: no file {a.provenance}"
        assert a.check != "none" or a.why_not_checked, f"{a.name}: says not why it is not compared"


@pytest.mark.parametrize("art", [a for a in MANIFEST.artefacts if a.command[0] == "bench"],
                         ids=lambda a: a.name)
def test_a_benchmarks_declared_inputs_cover_what_its_config_reads(art):
    # a model folder covers its seed folders; a declared seed folder covers only itself
    missing = [i for i in R.bench_inputs(ROOT / art.command[1])
               if not any(i == d or i.startswith(d.rstrip("/") + "/") for d in art.inputs)]
    assert not missing, f"{art.name}: inputs lack {sorted(missing)}"


def test_a_seed_trained_after_a_benchmark_leaves_it_current_if_it_does_not_play_it(tmp_path):
    """The ablation plays seeds 0-2 of a five-seed folder: seeds 3 and 4 are not what it read."""
    reads = R.bench_inputs(ROOT / "configs" / "ablation_learned.yaml")
    noent = [i for i in reads if i.startswith("results/models/ppo_suite_settle_8m_noent/")]
    assert noent == [f"results/models/ppo_suite_settle_8m_noent/seed{s}" for s in (0, 1, 2)]
    art = MANIFEST.named(["ablation_learned"])[0]
    assert "results/models/ppo_suite_settle_8m_noent/seed3" not in art.inputs
    assert not any(i == "results/models/ppo_suite_settle_8m_noent" for i in art.inputs)


def test_a_key_every_includer_replaces_is_not_read_from_the_included_file():
    # tune_suite.yaml names its own controllers: a training's learning curve, which reads it,
    # does not read the suite's entries, but it does read the suite's tasks
    keys = R._replaced_by_includers("configs/suite.yaml", ["configs/tune_suite.yaml", "configs/ppo.yaml"])
    assert "controllers" in keys and "variants" not in keys
    assert R._replaced_by_includers("configs/suite.yaml", ["configs/ppo.yaml"]) == set()


def test_models_and_tuned_files_come_before_the_benchmarks_that_read_them():
    order = [a.name for a in R.order(MANIFEST, ["suite", "paper_tuned"])]
    assert order == ["suite", "paper_tuned"]  # only what was asked, in dependency order
    assert set(R.needs(MANIFEST.named(["suite"])[0], MANIFEST)) == {
        "models-ppo_suite_settle_8m_noent", "models-sac_suite_tuned", "models-ppo_residual",
        "tuned-suite-pid_pbvs", "tuned-suite-ibvs", "tuned-suite-mpc"}
    everything = [a.name for a in R.order(MANIFEST, ["suite", "models-sac_suite_tuned", "tuned-suite-sac"])]
    at = everything.index
    assert at("tuned-suite-sac") < at("models-sac_suite_tuned") < at("suite")


def _git(*args):
    return subprocess.run(["git", *args], capture_output=True, text=True, cwd=ROOT).stdout.strip()


@pytest.mark.skipif(_git("rev-parse", "--is-shallow-repository") != "false",
                    reason="needs a full (not shallow) git clone")
def test_an_artefact_is_stale_when_an_input_changed_after_its_commit(tmp_path):
    first = _git("rev-list", "--max-parents=0", "HEAD").splitlines()[0]
    for name, commit in (("old", first), ("new", _git("rev-parse", "HEAD"))):
        (tmp_path / f"{name}.json").write_text(json.dumps({"git_commit": commit}))
    manifest = R.Manifest(artefacts=[
        R.Artefact(name="old", path="results/old", command=["bench", "x.yaml"],
                   inputs=["pyproject.toml"], provenance=[str(tmp_path / "old.json")], check="none",
                   why_not_checked="test"),
        R.Artefact(name="reader", path="results/reader", command=["bench", "y.yaml"],
                   inputs=["results/old"], provenance=[str(tmp_path / "new.json")], check="none",
                   why_not_checked="test"),
        R.Artefact(name="code-only", path="results/c", command=["table1"], inputs=[],
                   provenance=[str(tmp_path / "old.json")], check="none", why_not_checked="test"),
        R.Artefact(name="unmade", path="results/u", command=["table1"], inputs=["README.md"],
                   provenance=[str(tmp_path / "none.json")], check="none", why_not_checked="test")])
    stale = R.staleness(manifest)
    assert stale["old"].startswith("changed: pyproject.toml")
    assert stale["reader"] == "needs stale old"
    assert stale["code-only"] == "" and stale["unmade"] == "unknown: no provenance"


def test_the_shipped_artefacts_are_current(capsys):
    """Nothing committed was made before a change to what it reads (comments and a task's prose
    aside): ``pipealign reproduce --list`` says current for every artefact."""
    if _git("rev-parse", "--is-shallow-repository") != "false":
        pytest.skip("needs a full (not shallow) git clone")
    stale = {k: v for k, v in R.staleness(MANIFEST).items() if v}
    assert not stale
    assert main(["reproduce", "--list"]) == 0
    assert "quick" in capsys.readouterr().out


def test_reproduce_refuses_bad_input(capsys):
    assert main(["reproduce", "nonesuch", "--check"]) == 2
    assert "unknown artefact nonesuch" in capsys.readouterr().err
    assert main(["reproduce", "--list", "--check"]) == 2
    assert "one of --list, --check or --stale" in capsys.readouterr().err


def test_a_bad_manifest_names_the_field(tmp_path):
    bad = tmp_path / "m.yaml"
    bad.write_text(yaml.safe_dump({"artefacts": [{"name": "x", "path": "results/x"}]}))
    with pytest.raises(ValueError, match="command"):
        R.load_manifest(bad)


# -- another BLAS kernel ------------------------------------------------------------------

def _other_kernel() -> str | None:
    """An OpenBLAS core type this CPU runs that numpy is not using now (None: no such choice)."""
    from threadpoolctl import threadpool_info

    from pipealign.benchmarks.running.provenance import numerics

    now = {i.get("architecture") for i in threadpool_info() if i.get("internal_api") == "openblas"}
    if not now:  # numpy is not on OpenBLAS here: OPENBLAS_CORETYPE would change nothing
        return None
    simd = set(numerics()["cpu"]["simd"])
    for kernel, needs in (("Haswell", {"avx2", "fma"}), ("Sandybridge", {"avx"}), ("Nehalem", {"sse4_2"})):
        if needs <= simd and kernel not in now:
            return kernel
    return None


def test_the_quick_bench_regenerates_within_tolerance_under_another_blas_kernel(tmp_path):
    """``pipealign reproduce quick --check`` with OpenBLAS forced onto another kernel (Haswell
    runs on any AVX2 machine): the committed goldens must not carry the kernel that made them."""
    kernel = _other_kernel()
    if kernel is None:
        pytest.skip("no other OpenBLAS kernel for this CPU")
    env = {**os.environ, "OPENBLAS_CORETYPE": kernel}
    res = subprocess.run([sys.executable, "-m", "pipealign.cli", "reproduce", "quick", "--check",
                          "--keep", str(tmp_path)], capture_output=True, text=True, env=env,
                         cwd=ROOT, timeout=600)
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-3000:]
    assert "| quick | agrees |" in res.stdout
    record = json.loads((tmp_path / "quick" / "out" / "run.json").read_text())
    kernels = {b["core_type"] for b in record["numerics"]["blas"]}
    assert kernels == {kernel}, kernels  # it really ran on the other kernel


def test_the_lock_file_pins_every_dependency_of_the_package():
    """``requirements.lock`` (pip-tools) pins an exact version of everything pyproject.toml asks
    for, the dev and distributed extras included: what CI installs with it as constraints."""
    import re

    tomllib = pytest.importorskip("tomllib")  # Python 3.11+
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    wanted = [*project["dependencies"], *project["optional-dependencies"]["dev"],
              *project["optional-dependencies"]["distributed"]]
    pins = dict(re.findall(r"^([A-Za-z0-9_.-]+)==(\S+)", (ROOT / "requirements.lock").read_text(), re.M))
    pins = {k.lower().replace("_", "-"): v for k, v in pins.items()}
    names = [re.split(r"[<>=!~\[; ]", w, maxsplit=1)[0].lower().replace("_", "-") for w in wanted]
    assert not [n for n in names if n not in pins], "unpinned in requirements.lock"
    assert pins["torch"] == "2.13.0"  # the CPU build the machines carry


@pytest.mark.skipif(_git("rev-parse", "--is-shallow-repository") != "false",
                    reason="needs a full (not shallow) git clone")
def test_stale_rebuilds_from_a_clean_tree_what_reads_nothing_stale(tmp_path, monkeypatch, capsys):
    """A model before the benchmark that reads it, and the benchmark only once the rebuilt model
    is committed (results come from a clean tree); never from a dirty one."""
    from pipealign.benchmarks.running import provenance

    (tmp_path / "old.json").write_text(json.dumps(
        {"git_commit": _git("rev-list", "--max-parents=0", "HEAD").splitlines()[0]}))
    (tmp_path / "new.json").write_text(json.dumps({"git_commit": _git("rev-parse", "HEAD")}))
    manifest = R.Manifest(artefacts=[
        R.Artefact(name="reader", path="results/reader", command=["bench", "y.yaml"],
                   inputs=["results/model"], provenance=[str(tmp_path / "new.json")],
                   check="none", why_not_checked="test"),
        R.Artefact(name="model", path="results/model", command=["train", "x.yaml"],
                   inputs=["pyproject.toml"], provenance=[str(tmp_path / "old.json")],
                   check="none", why_not_checked="test")])
    built = []
    monkeypatch.setattr(R, "rebuild", lambda art: built.append(art.name))
    monkeypatch.setattr(provenance, "git_state", lambda: {"git_dirty": True, "git_dirty_paths": ["x.py"]})
    with pytest.raises(ValueError, match="clean tree.*x.py"):
        R.rebuild_stale(manifest, ["reader"])
    monkeypatch.setattr(provenance, "git_state", lambda: {"git_dirty": False, "git_dirty_paths": []})
    assert R.rebuild_stale(manifest, ["reader"]) == 0
    assert built == ["model"]  # reader's stale input pulled in, reader itself left for later
    assert "run --stale again for: reader (needs stale model)" in capsys.readouterr().out


def test_compare_warns_when_two_runs_numerics_differ(tmp_path):
    from pipealign.benchmarks.running.provenance import numerics, numerics_warnings

    here = numerics()
    assert here["blas"] and here["cpu"]["model"] and "env" in here
    other = json.loads(json.dumps(here))
    other["blas"][0]["core_type"] = "SomeOtherCore"
    for name, doc in (("a", here), ("b", here), ("c", other), ("d", None)):
        (tmp_path / name).mkdir()
        (tmp_path / name / "run.json").write_text(json.dumps({"numerics": doc} if doc else {}))
    folders = [str(tmp_path / n) for n in "abcd"]
    warnings = numerics_warnings(folders)
    assert len(warnings) == 2  # b is a's twin
    assert "c may not share their numerics" in warnings[0] and "SomeOtherCore" in warnings[0]
    assert "records no numerics" in warnings[1]


def test_every_committed_json_is_strict_json():
    """No NaN or Infinity in a committed JSON file (jq and browsers refuse them): writers use
    ``envs.files.strict_json``, which writes null."""
    from pipealign.envs.files import strict_json

    text = strict_json({"x": float("nan"), "y": [float("-inf"), 1.5]})
    assert json.loads(text) == {"x": None, "y": [None, 1.5]}

    def refuse(name):
        raise ValueError(name)

    for path in _git("ls-files", "*.json").splitlines():
        json.loads((ROOT / path).read_text(), parse_constant=refuse)  # raises on NaN, Infinity


def test_a_key_an_artefacts_own_config_replaces_is_not_read_from_what_it_includes():
    # tune_suite.yaml names its own controllers: the suite's entries (suite.yaml, which it
    # includes) can change without making the classical studies stale; the variants it takes
    # from suite.yaml (a list it does not set) still count, and so do merged mappings.
    replaced = R._replaced_keys("configs/tune_suite.yaml")
    assert "controllers" in replaced and "variants" not in replaced and "tuning" not in replaced
    assert R._replaced_keys("configs/no-such.yaml") == set()
