"""``pipealign evaluate`` and ``pipealign leaderboard``: one entry on a suite's frozen split,
ranked beside the suite's committed entries, which are read from their results folder (its
config and scenario hashes checked against the suite's config), never rerun.

The entry's folder is a results folder of its own (``episodes.csv``, ``summary.*``,
``report.html``, ``run.json``, whose ``entry`` section records the spec, a SHA-256 of its
source file, its declared tuning, whether it reads ground truth and the suite it was ranked
on), plus the merged tables:

* ``merged_leaderboard.md`` / ``.csv``: the suite's leaderboard with the entry's column. The
  committed entries' cells (IQMs, intervals, aggregate) are the committed ``summary.csv`` and
  ``aggregate.csv`` as they are; the entry's come from its own episodes with the same
  statistics, its P(better than the baseline) paired with the baseline's committed episodes.
* ``merged_discrimination.csv``: the committed pairs as committed, and each entry's pairs with
  every committed entry, Holm within each task over that entry's pairs (the committed pairs keep
  their family), verdicts against the suite's practical differences. Entries merged together
  are not paired with each other (each is compared with the committed field).

With ``--scenarios N`` (a quick look on the split's first N scenarios) nothing committed can be
kept as it is: every cell and pair is recomputed from the committed episodes of those N
scenarios, and the tables say so.
"""

from __future__ import annotations

import csv
import inspect
import json
import sys
from dataclasses import dataclass
from pathlib import Path

import yaml

from pipealign.benchmarks.analysis.aggregate import aggregate_rows
from pipealign.benchmarks.analysis.episodes import COLUMNS, rows_from_csv
from pipealign.benchmarks.analysis.suite import (
    DISCRIMINATION_COLUMNS,
    LEADERBOARD_NOTE,
    discrimination_rows,
    leaderboard,
    suite_summary_rows,
)
from pipealign.benchmarks.analysis.summary import summary_rows
from pipealign.benchmarks.jobs.bench import add_timing, read_run, run_clock
from pipealign.benchmarks.jobs.failures import Failures
from pipealign.benchmarks.jobs.outputs import check_entry_out, check_folder, check_new_file
from pipealign.benchmarks.jobs.verify import verified
from pipealign.benchmarks.reports.html_report import write_report
from pipealign.benchmarks.reports.report import csv_text, summary_note, tuning_budgets, write_outputs
from pipealign.benchmarks.running import runner
from pipealign.benchmarks.running.provenance import provenance
from pipealign.benchmarks.spec.config import BenchConfig, load_bench_config
from pipealign.benchmarks.spec.names import path_name
from pipealign.benchmarks.spec.packaged import suite_reference
from pipealign.benchmarks.spec.scenarios import scenarios as split_scenarios
from pipealign.controllers import controller_class
from pipealign.controllers.ppo import models_not_needed
from pipealign.controllers.registry import controller_config, source_digest
from pipealign.envs.files import atomic_write, strict_json
from pipealign.envs.world.scenario import ScenarioSet


@dataclass
class Evaluation:
    """What :func:`evaluate` returns: the entry's folder, its label, its episode rows (typed as
    ``episodes.csv``'s) and the merged leaderboard's text."""

    folder: Path
    label: str
    rows: list[dict]
    leaderboard: str

    def frame(self):
        """The rows as a pandas DataFrame (pip install pandas)."""
        try:
            import pandas as pd
        except ImportError:
            raise ImportError("Evaluation.frame needs pandas: pip install pandas") from None
        return pd.DataFrame(self.rows, columns=COLUMNS)


def _tuned_params(path: Path, suite: BenchConfig, spec: str) -> tuple[dict, dict]:
    """A tuned file's params and its study's declared budget; ValueError when it is no tune
    output for ``spec`` or was tuned on the suite's evaluation split (naming both seeds)."""
    try:
        doc = yaml.safe_load(Path(path).read_text()) or {}
    except (OSError, yaml.YAMLError) as exc:
        raise ValueError(f"--tuned {path}: cannot read it ({exc})") from None
    named = doc.get("controller")
    try:  # the same class, however its spec is written (a relative or an absolute path)
        same = isinstance(named, str) and controller_class(named) is controller_class(spec)
    except ValueError:
        same = False
    if not isinstance(doc.get("params"), dict) or not same:
        raise ValueError(f"--tuned {path}: not pipealign tune's output for {spec!r} "
                         f"(its controller is {named!r})")
    if doc.get("kind") == "recipe":
        raise ValueError(f"--tuned {path}: a tuned training recipe, not a controller's parameters: "
                         "train its models and evaluate with --config '{\"models_dir\": ...}'")
    study = doc.get("study") or {}
    seed = (study.get("tuning_split") or {}).get("master_seed")
    if seed is None:
        raise ValueError(f"--tuned {path}: it records no tuning split (study.tuning_split.master_seed)")
    if seed == suite.scenarios.master_seed:
        raise ValueError(f"--tuned {path}: tuned on master seed {seed}, the evaluation split of "
                         f"{suite.name} (scenarios.master_seed {suite.scenarios.master_seed}): an "
                         "entry is tuned on a tuning split, never on the scenarios it is ranked on")
    budget = {k: study.get(k) for k in ("budget", "trials", "trials_complete", "trials_pruned",
                                        "episodes_run", "steps_run", "steps_budget", "trials_time_s")}
    return doc["params"], {"tuned_file": str(path), "tuning_master_seed": seed, **budget}


def _source(cls) -> str | None:
    try:
        return str(Path(inspect.getfile(getattr(cls, "wrapped", cls))))
    except (TypeError, OSError):
        return None


def _committed(suite: BenchConfig, results: Path) -> tuple[BenchConfig, dict]:
    with models_not_needed():  # its learned entries' models stay in the repository
        cfg, record = read_run(results)
    if record["config_hash"] != suite.config_hash:
        raise ValueError(f"{results}: made from another suite config (config hash "
                         f"{record['config_hash']}; {suite.name}'s is {suite.config_hash} here): "
                         f"rerun pipealign bench on it, or pass the matching --results")
    here = ScenarioSet(name=suite.name, scenarios=tuple(split_scenarios(suite))).content_hash
    if record["scenario_hash"] != here:
        raise ValueError(f"{results}: its episodes ran other scenarios ({record['scenario_hash']}) "
                         f"than {suite.name} draws here ({here}): rerun pipealign bench on it")
    return cfg, record


def committed_bounds(results: Path) -> dict[tuple[str, str], list[float]]:
    """Each (task, scenario)'s time-optimal bounds as the committed episodes recorded them (the
    same scenarios and rig, so the same bounds): a suite's bounds take two minutes to solve."""
    out = {}
    for r in rows_from_csv(_read_csv(Path(results) / "episodes.csv")):
        out.setdefault((r["variant"], r["scenario"]), [r["oracle_settling_s"], r["oracle_recovery_s"]])
    return out


def _read_csv(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


_TEXT_COLUMNS = {"task", "controller", "controller_a", "controller_b", "verdict", "decided_by",
                 "role"}  # kept as written, an empty one too (never NaN)


def _typed(records: list[dict[str, str]]) -> list[dict]:
    """A committed table's rows with numbers as floats and flags as bools, for the merge."""
    out = []
    for rec in records:
        row = {}
        for k, v in rec.items():
            if k in _TEXT_COLUMNS:
                row[k] = v
            elif v in ("True", "False"):
                row[k] = v == "True"
            elif v.lstrip("-").isdigit():
                row[k] = int(v)
            else:
                try:
                    row[k] = float(v) if v != "" else float("nan")
                except ValueError:
                    row[k] = v
        out.append(row)
    return out


def _spec_of(cls: type, workers: int | None) -> tuple[str, int | None]:
    """A class handed to :func:`evaluate` as the spec that names it, and the workers it can run
    in: one importable by module and name runs anywhere; one defined in a notebook or a
    function runs in this process (its module cannot be imported by a worker)."""
    from pipealign.controllers import REGISTRY
    from pipealign.controllers.registry import adapt

    named = [k for k, v in REGISTRY.items() if v is cls or getattr(v, "wrapped", None) is cls]
    if named:
        return named[0], workers
    spec = f"{cls.__module__}:{cls.__qualname__}"
    if cls.__module__ != "__main__" and "<locals>" not in cls.__qualname__:
        return spec, workers
    REGISTRY[spec] = adapt(cls, spec)
    return spec, 1


def unguarded_main_script() -> bool:
    """Whether this call comes from a script's top level outside ``if __name__ ==
    "__main__":``: a benchmark worker (forkserver) imports the main script, and would run the
    call again, and die. Read from the caller's line in the script's own syntax tree."""
    import ast

    main = sys.modules.get("__main__")
    path = getattr(main, "__file__", None)
    if not path:  # a notebook, a REPL, python -c: no script for a worker to import
        return False
    frame = inspect.currentframe()
    while frame is not None and not (frame.f_globals is vars(main) and frame.f_code.co_name == "<module>"):
        frame = frame.f_back
    if frame is None:  # not called from the script's top level (a thread, a callback)
        return False
    try:
        tree = ast.parse(Path(path).read_text())
    except (OSError, SyntaxError, UnicodeDecodeError, ValueError):
        return False
    line = frame.f_lineno
    for node in tree.body:
        if isinstance(node, ast.If) and node.lineno <= line <= (node.end_lineno or node.lineno) \
                and "__name__" in ast.unparse(node.test) and "__main__" in ast.unparse(node.test):
            return False
    return True


def evaluate(spec, suite: str | Path = "configs/suite.yaml", out: str | Path = "runs/entry",
             *, config: dict | None = None, label: str | None = None, tuned: str | Path | None = None,
             scenarios: int | None = None, results: str | Path | None = None,
             workers: int | None = None, store: str | Path = "runs/episodes",
             progress: bool = False, argv: list[str] | None = None) -> Evaluation:
    """Run ``spec`` (a controller's name or spec, or its class) on ``suite``'s frozen split and
    write ``out`` (the module's docstring); what ``pipealign evaluate`` does, for a notebook."""
    if not isinstance(spec, str):
        spec, workers = _spec_of(spec, workers)
    if workers != 1 and unguarded_main_script():  # a worker would run the script's call again
        print("note: pipealign.evaluate runs in this process (1 worker): the script calls it "
              'outside `if __name__ == "__main__":` (add the guard to use more)', file=sys.stderr)
        workers = 1
    with models_not_needed():  # the committed entries are read, never run: no models needed
        suite_cfg = load_bench_config(suite)
    if suite_cfg.run.report != "suite":
        raise ValueError(f"--suite {suite}: not a suite (run.report is {suite_cfg.run.report!r})")
    # The suite's reference: --results, else the working folder's results/<suite> (a checkout's,
    # so a maintainer's rebuild is seen), else the package's copy (pyproject.toml's package data).
    results, where = (Path(results), "--results") if results else suite_reference(suite_cfg.name)
    print(f"the suite's reference: {results}/ ({where})", flush=True)
    committed_cfg, record = _committed(suite_cfg, results)
    cls = controller_class(spec)  # ValueError naming the spec
    if cls.uses_ground_truth:
        raise ValueError(f"{spec!r} reads ground truth (an oracle): it cannot enter a leaderboard")
    if tuned is not None and label is None:
        label = f"{cls.name}.tuned"  # the label rule of the committed entries
    try:  # the entry's label names its folders in the store and its files in the report
        path_name(label if label is not None else cls.name)
    except ValueError as exc:
        what = "--label" if label is not None else f"--label (default the controller's name, {cls.name!r})"
        raise ValueError(f"{what}: {exc}") from None
    params, declared = ({}, {"tuning": "none: the entry's own parameters"}) if tuned is None \
        else _tuned_params(Path(tuned), suite_cfg, spec)
    doc = suite_cfg.record()
    doc["controllers"] = [{"name": spec, "label": label, "config": {**params, **(config or {})}}]
    doc["run"] = {**doc["run"], "baseline": None}
    if scenarios is not None:
        if not 1 <= scenarios <= suite_cfg.scenarios.n:
            raise ValueError(f"--scenarios: 1 to {suite_cfg.scenarios.n}, got {scenarios}")
        doc["scenarios"] = {**doc["scenarios"], "n": scenarios}
    entry_cfg = BenchConfig.model_validate(doc)
    key = entry_cfg.controllers[0].key
    keys = [c.key for c in committed_cfg.controllers]
    if key in keys:
        raise ValueError(f"--label: {key!r} is a committed entry of {suite_cfg.name}; name the "
                         "entry otherwise (--label)")

    out = check_entry_out(out, key, suite_cfg.config_hash, results)  # before any episode
    check_folder(store, "--store")
    clock = run_clock(entry_cfg, Path(store), workers or entry_cfg.run.workers)
    origin = provenance(argv or ["evaluate", spec])  # before any output is written
    results_ = runner.run(entry_cfg, Path(store), workers or entry_cfg.run.workers, progress=progress)
    sset = ScenarioSet(name=entry_cfg.name, scenarios=tuple(split_scenarios(entry_cfg)))
    _, summary = write_outputs(out, entry_cfg, results_, committed_bounds(results), sset.content_hash,
                               origin)
    inner = getattr(cls, "wrapped", cls)
    run = json.loads((out / "run.json").read_text())
    run["entry"] = {"spec": spec, "label": key, "class": f"{inner.__module__}.{inner.__qualname__}",
                    "source": _source(cls), "source_sha256": source_digest(cls),
                    "declared_tuning": declared,
                    "uses_ground_truth": bool(cls.uses_ground_truth),
                    "suite": {"config": str(suite), "results": str(results),
                              "config_hash": record["config_hash"],
                              "scenario_hash": record["scenario_hash"], "scenarios": scenarios
                              or suite_cfg.scenarios.n}}
    atomic_write(out / "run.json", strict_json(run, indent=1))
    mine = rows_from_csv(_read_csv(out / "episodes.csv"))
    text = merge(suite_cfg, [results, out], out)
    # The entry's page opens with the comparison, which exists only now that merge wrote it.
    write_report(out, entry_cfg, summary, _typed(_read_csv(out / "aggregate.csv")), run,
                 summary_note(entry_cfg), entry=key)
    add_timing(out, clock)  # the run, its folder and the merged tables
    return Evaluation(out, key, mine, text)


def merge(suite: BenchConfig, folders: list[Path], out: Path | None = None) -> str:
    """The merged leaderboard of a suite's committed folder (first) and entry folders; written
    to ``out`` as ``merged_*`` files when given. Returns its markdown."""
    base, *entries = (Path(f) for f in folders)
    committed_cfg, _ = _committed(suite, base)
    committed = rows_from_csv(_read_csv(base / "episodes.csv"))
    keys = [c.key for c in committed_cfg.controllers if not controller_class(c.name).uses_ground_truth]
    entry_rows, entry_keys, budgets = [], [], tuning_budgets(committed_cfg)
    checked: dict[str, dict] = {}  # the entries pipealign verify checked, by label
    for folder in entries:
        run = json.loads((folder / "run.json").read_text()) if (folder / "run.json").is_file() else {}
        entry = run.get("entry") if isinstance(run.get("entry"), dict) else None
        if entry is None:
            raise ValueError(f"{folder}: not a folder of pipealign evaluate (no entry in run.json)")
        if entry.get("suite") and entry["suite"]["config_hash"] != committed_cfg.config_hash:
            raise ValueError(f"{folder}: evaluated on another suite config "
                             f"({entry['suite']['config_hash']}, not {committed_cfg.config_hash})")
        rows = rows_from_csv(_read_csv(folder / "episodes.csv"))
        labels = sorted({r["controller"] for r in rows})
        if not labels:
            raise ValueError(f"{folder}: its episodes.csv holds no episode")
        ran = {(r["variant"], r["scenario"]) for r in rows}
        if entry_rows and ran != {(r["variant"], r["scenario"]) for r in entry_rows}:
            raise ValueError(f"{folder}: ran {len({s for _, s in ran})} scenarios per task, the "
                             "folders before it another set (a --scenarios slice and a whole split "
                             "cannot share a leaderboard: their pairs need the same scenarios)")
        clash = [x for x in labels if x in keys or x in entry_keys]
        if clash:
            raise ValueError(f"{folder}: entry {clash[0]!r} is already on the leaderboard")
        entry_rows += rows
        entry_keys += labels
        if (record := verified(folder, run)) is not None:
            checked[labels[0]] = record
        tuning = (entry.get("declared_tuning") or {})
        if tuning.get("tuned_file"):
            budgets.append({"entry": labels[0], **{k: tuning.get(k) for k in (
                "tuned_file", "budget", "trials", "trials_pruned", "episodes_run", "steps_run",
                "steps_budget", "trials_time_s")}})
    ids = {(r["variant"], r["scenario"]) for r in entry_rows}
    whole = {(r["variant"], r["scenario"]) for r in committed} <= ids
    if not whole:  # a slice: the committed entries on the same scenarios, recomputed
        committed = [r for r in committed if (r["variant"], r["scenario"]) in ids]
    rows = committed + entry_rows  # the committed first: their cells keep their bootstrap seeds
    cfg, samples, seed = committed_cfg, committed_cfg.run.bootstrap_samples, committed_cfg.run.seed
    margins = {v.label: v.practical_difference for v in cfg.variants}
    scored = [v.label for v in cfg.variants if v.role == "scored"]
    baseline = cfg.run.baseline
    if whole:
        table = _typed(_read_csv(base / "summary.csv"))
        aggregate = _typed(_read_csv(base / "aggregate.csv"))
        disc = _typed(_read_csv(base / "discrimination.csv"))
    else:
        table, aggregate, disc = [], [], []
    for label in entry_keys if whole else keys + entry_keys:
        mine = [r for r in rows if r["controller"] == label]
        with_base = [r for r in rows if r["controller"] == baseline] + mine if label != baseline else mine
        table += suite_summary_rows(summary_rows(mine, cfg))
        aggregate += [a for a in aggregate_rows(with_base, baseline, samples, seed + 101, scored)
                      if a["controller"] == label]
    pool = keys + entry_keys
    if whole:  # each entry against the committed ones, a family of its own per task
        for label in entry_keys:
            disc += discrimination_rows(rows, keys + [label], samples, seed + 211, margins,
                                        pairs_with=label)
    else:  # a slice: every pair recomputed, entries against entries too
        disc = discrimination_rows(rows, pool, samples, seed + 211, margins)
    text, board = leaderboard(cfg, table, aggregate, disc, pool, rows, budgets)
    note = (f"Entries evaluated beside the committed {cfg.name} ({base}): "
            + ("the committed cells as committed; each entry's pairs with every committed entry "
               "form their own family per task (Holm). " if whole else
               f"a slice of {len({s for _, s in ids})} scenarios per task: every cell and pair "
               "recomputed on it, so no committed number applies. ")
            + "The committed entries' episodes are read from episodes.csv (6 decimals), never rerun.\n\n")
    text = f"# {cfg.name}: merged leaderboard\n\n" + note + _verified_note(checked) + LEADERBOARD_NOTE \
        + _mark_verified(text, checked)
    if out is not None:
        atomic_write(out / "merged_leaderboard.md", text)
        atomic_write(out / "merged_leaderboard.csv",
                     csv_text(board, list(dict.fromkeys(k for r in board for k in r))))
        atomic_write(out / "merged_discrimination.csv", csv_text(disc, DISCRIMINATION_COLUMNS))
    return text


def _verified_note(checked: dict[str, dict]) -> str:
    return "".join(f"{label} (verified): pipealign verify reran {len(r['episodes_rerun'])} of its "
                   f"{r['episodes_total']} episodes (seed {r['seed']}) from its source and they "
                   f"agreed within the stated tolerances (pipealign {r.get('pipealign')}, commit "
                   f"{str(r.get('git_commit'))[:12]}, {r.get('at')}).\n\n"
                   for label, r in checked.items())


def _mark_verified(text: str, checked: dict[str, dict]) -> str:
    """The tables' header rows with "(verified)" beside each checked entry's name."""
    lines = text.split("\n")
    for i, line in enumerate(lines):
        if line.startswith("| task |"):
            for label in checked:
                line = line.replace(f"| {label} |", f"| {label} (verified) |")
            lines[i] = line
    return "\n".join(lines)


def evaluate_command(args) -> int:
    """``pipealign evaluate``: the entry's run, its folder and the merged leaderboard, then a
    line counting the failed episodes with the first one's reason. Exit 1 (RuntimeError) when
    every episode of the entry failed; a bad ``--config`` is one line naming the field (exit 2)
    before anything runs."""
    if args.config_json is not None:  # the field named as check names it, not the suite's dump
        controller_config(args.controller, args.config_json)
    ev = evaluate(args.controller, args.suite, args.out, config=args.config_json, label=args.label,
                  tuned=args.tuned, scenarios=args.scenarios, results=args.results,
                  workers=args.workers, store=args.store, progress=not args.no_progress,
                  argv=["pipealign", *args.argv])
    board = ev.leaderboard
    print(board[board.index("| task |"):].split("\n\n")[0])
    failures = Failures.of_rows(ev.rows)
    print(f"\nwrote {ev.folder}/ ({len(ev.rows)} episodes of {ev.label}, {failures.failed} "
          "failed; merged_leaderboard.md)")
    if failures.verdict():
        raise RuntimeError(failures.verdict())
    if failures.failed:
        print(failures.line())
    return 0


def leaderboard_command(args) -> int:
    """``pipealign leaderboard``: merge entry folders into the suite's leaderboard; a folder
    that does not exist is named as such (exit 2)."""
    if args.out:
        check_new_file(args.out, "--out")
    for folder in (args.suite_dir, *args.entries):
        if not Path(folder).is_dir():
            raise ValueError(f"{folder}: the folder does not exist" if not Path(folder).exists()
                             else f"{folder}: not a folder")
    with models_not_needed():  # the committed entries are read, never run: no models needed
        cfg, _ = read_run(Path(args.suite_dir))
    text = merge(cfg, [Path(args.suite_dir), *map(Path, args.entries)])
    if args.out:
        atomic_write(Path(args.out), text)
        print(f"wrote {args.out}")
    else:
        print(text, end="")
    return 0
