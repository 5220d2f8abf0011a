"""Tuning a controller's parameters on a tuning split (``pipealign tune``), with Optuna.

The split is the config's ``tuning`` section (``TuningSpec``): random offsets and steps drawn
from a master seed that differs from every evaluation split's (the config's own
``scenarios.master_seed`` and that of every benchmark config beside it), on the config's env,
metrics and variants. The search space is the controller's own (``Config.suggest(trial)``,
beside its ``Config``, the designer's ranges in its docstring). A trial runs the split's
scenarios in batches of ``tuning.batch``; after each batch it reports the running objective,
the mean over tasks of each task's IQM (``objective: iqm``, the suite's aggregate) or mean of
the episodes' normalized scores (bound / settling time, or a tracking task's share of the disturbance
rejected; 0 when censored or failed), and a median pruner
stops trials that fall below the median of earlier trials at the same batch.

Determinism: every trial's sampler is a TPE sampler seeded from ``(sampler_seed, trials
finished)``, so a study's suggestions depend only on its seed and history: an interrupted
study, resumed (the same name, in its sqlite file under ``runs/tune/``), continues as the
uninterrupted one would, and the worker count changes nothing (episodes are pure functions of
their tasks). A trial left running by a killed process is marked failed on resume and rerun.
A study is driven by one process at a time.

The output, ``tuned/<controller>.yaml`` beside the config (written atomically), holds the
tuned parameters (what a benchmark's ``params: tuned`` reads), the search's own choices and
the study's provenance: trials, episode budget (trials x scenarios x variants, the same for
every controller a config tunes), best and designed values, sampler seed, commit, git_dirty.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import time
from pathlib import Path

import numpy as np
import yaml
from tqdm import tqdm

from pipealign.benchmarks.analysis.episodes import episode_row, lunette_limits, tracking_references
from pipealign.benchmarks.analysis.stats import iqm
from pipealign.benchmarks.jobs.outputs import check_file, check_folder
from pipealign.benchmarks.running.provenance import provenance
from pipealign.benchmarks.running.runner import EpisodePool, oracle_bounds, tasks
from pipealign.benchmarks.spec.config import BenchConfig, load_bench_config
from pipealign.benchmarks.spec.names import path_name
from pipealign.benchmarks.spec.scenarios import scenarios, variants
from pipealign.controllers import ControllerConfig, controller_class
from pipealign.envs.files import atomic_write


def tunable(name: str) -> type:
    """The controller class of ``name`` if it declares a search space (``Config.suggest``)."""
    cls = controller_class(name)
    if not hasattr(cls.Config, "suggest"):
        raise ValueError(f"--controller: {name!r} declares no search space (Config.suggest); "
                         "tunable: " + ", ".join(sorted(_tunable_names())))
    return cls


def _tunable_names() -> list[str]:
    from pipealign.controllers import REGISTRY

    return [n for n, c in REGISTRY.items() if hasattr(c.Config, "suggest")]


def evaluation_seeds(folder: Path) -> dict[int, list[str]]:
    """``{scenarios.master_seed: [config names]}`` of the benchmark configs in ``folder``."""
    out: dict[int, list[str]] = {}
    for path in sorted(Path(folder).glob("*.yaml")):
        try:
            cfg = load_bench_config(path)
        except ValueError:  # not a benchmark config (a training config, a broken one)
            continue
        out.setdefault(cfg.scenarios.master_seed, []).append(path.name)
    return out


def check_split(cfg: BenchConfig, folder: Path | None) -> None:
    """The tuning split must exist and share its master seed with no evaluation split."""
    if cfg.tuning is None:
        raise ValueError("tuning: the config has no tuning split: add tuning: {master_seed: N, "
                         "scenarios: N} (N differing from every scenarios.master_seed), or "
                         "--set tuning.master_seed=N")
    seed = cfg.tuning.master_seed
    clashes = evaluation_seeds(folder).get(seed, []) if folder is not None else []
    if clashes:
        raise ValueError(f"tuning.master_seed: {seed} is the evaluation split's "
                         f"scenarios.master_seed of {', '.join(clashes)}: tune on another seed")


def split_config(cfg: BenchConfig, name: str, base: dict | None = None) -> BenchConfig:
    """The tuning split as a benchmark of one controller (``base``, else its designed parameters,
    those of the config's own entry for ``name`` if it has one): the config's env, metrics and
    variants."""
    t = cfg.tuning
    if base is None:
        base = next((c.config for c in cfg.controllers if c.name == name and c.params == "designed"), {})
    doc = cfg.record()
    doc.pop("tuning")
    doc.pop("fig7", None)
    doc["scenarios"] = {"kind": "random", "n": t.scenarios, "master_seed": t.master_seed,
                        "radius_mm": t.radius_mm, "step_radius_mm": t.step_radius_mm}
    doc["controllers"] = [{"name": name, "config": base}]
    if t.variants is not None:
        doc["variants"] = [v for v in doc["variants"] if v["label"] in t.variants]
    doc["env"] = {**doc["env"], **t.env}
    doc["run"] = {**doc["run"], "baseline": None}
    return BenchConfig.model_validate(doc)


def suggested_config(name: str, trial, base: dict) -> ControllerConfig:
    """The controller's ``Config`` for ``trial``: the search's choices over ``base``."""
    cls = tunable(name)
    chosen = cls.Config.suggest(trial).model_dump(mode="json", exclude_unset=True)
    return cls.Config(**{**base, **chosen})


class Objective:
    """Runs a trial's batches and scores them (the module's docstring)."""

    def __init__(self, split: BenchConfig, pool: EpisodePool, batch: int, workers: int):
        self.split, self.pool = split, pool
        self.tasks = tasks(split)
        ids = [s.id for s in scenarios(split)]
        self.batches = [set(ids[i:i + batch]) for i in range(0, len(ids), batch)]
        self.bounds = oracle_bounds(split, workers)
        self.limits = lunette_limits(split)
        self.references = tracking_references(split)
        self.episodes_run = self.steps_run = 0
        self.full_steps = {v.label: split.variant_env(v).plant()[2] for v in variants(split)}

    def steps_per_trial(self) -> int:
        """The env steps of a full trial: every task of the split run to its horizon."""
        return sum(self.full_steps[t.variant] for t in self.tasks)

    def scores(self, config: ControllerConfig, batch: set[str]) -> list[dict]:
        todo = [dataclasses.replace(t, controller_config=config)
                for t in self.tasks if t.scenario.id in batch]
        results = self.pool.map(todo)
        self.episodes_run += len(todo)
        # What ran: a terminated episode its steps, a crashed one its whole horizon.
        self.steps_run += sum(len(r["arrays"]["t_s"]) if r["ok"] else self.full_steps[t.variant]
                              for t, r in zip(todo, results, strict=True))
        return [episode_row(t.key, r, self.bounds, self.split, self.limits, self.references)
                for t, r in zip(todo, results, strict=True)]

    def __call__(self, config: ControllerConfig, kind: str, trial=None) -> tuple[float, list[dict]]:
        rows: list[dict] = []
        value = math.nan
        for step, batch in enumerate(self.batches):
            rows += self.scores(config, batch)
            value = aggregate_score(rows, kind)
            if trial is not None:
                trial.report(value, step)
                if trial.should_prune():
                    return value, rows
        return value, rows


def aggregate_score(rows: list[dict], kind: str) -> float:
    """The mean over tasks of each task's IQM (or mean) of its episodes' normalized scores (NaN:
    no bound, left out): every task weighs the same, as in the suite's aggregate, so a task
    whose episodes all score low is not trimmed away as a pooled IQM would."""
    per_task: dict[str, list[float]] = {}
    for r in rows:
        per_task.setdefault(r["variant"], []).append(r["score"])
    values = []
    for scores in per_task.values():
        x = np.asarray(scores, float)
        x = x[np.isfinite(x)]
        if x.size:
            values.append(float(iqm(x)) if kind == "iqm" else float(np.mean(x)))
    return float(np.mean(values)) if values else 0.0


def study_name(cfg: BenchConfig, name: str) -> str:
    """``<config>-<controller>-<digest>``: the digest of everything that changes a trial's
    value or the sampler's path, so a changed split starts a new study instead of resuming."""
    split = split_config(cfg, name)
    tuning = cfg.tuning.model_dump(mode="json", exclude={"trials"})
    for key, unset in (("variants", None), ("env", {}), ("set", None), ("budget", "trials")):
        # a study as before them
        if tuning[key] == unset:
            del tuning[key]
    doc = {"split": split.config_hash, "tuning": tuning, "controller": name}
    digest = hashlib.sha256(json.dumps(doc, sort_keys=True).encode()).hexdigest()[:10]
    short = controller_class(name).name if ":" in name else name  # a plugin's spec: its name
    return f"{cfg.name}-{short}-{digest}"


def _sampler(optuna, cfg: BenchConfig, finished: int):
    seed = int(np.random.SeedSequence([cfg.tuning.sampler_seed, finished]).generate_state(1)[0])
    return optuna.samplers.TPESampler(seed=seed, n_startup_trials=cfg.tuning.startup_trials)


def tune(cfg: BenchConfig, name: str, store: Path, out: Path, workers: int = 1,
         backend: str = "local", address: str | None = None, trials: int | None = None,
         progress: bool = True, argv: list[str] = (), config_folder: Path | None = None) -> dict:
    """Run (or resume) the study of ``name`` on ``cfg``'s tuning split; write ``out``; return
    the document written."""
    try:
        import optuna
    except ImportError:
        raise ValueError("pipealign tune needs Optuna: pip install optuna") from None
    from optuna.trial import TrialState

    check_split(cfg, config_folder)
    tunable(name)
    if trials is not None:
        cfg = cfg.model_copy(update={"tuning": cfg.tuning.model_copy(update={"trials": trials})})
    t = cfg.tuning
    origin = provenance(list(argv))  # before anything is written
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    split = split_config(cfg, name)
    base = split.controllers[0].config
    store = Path(store)
    store.mkdir(parents=True, exist_ok=True)
    sname = study_name(cfg, name)
    storage = optuna.storages.RDBStorage(f"sqlite:///{(store / f'{sname}.db').resolve()}")
    pruner = optuna.pruners.MedianPruner(n_startup_trials=t.pruner_startup_trials, n_warmup_steps=0)
    study = optuna.create_study(study_name=sname, storage=storage, direction="maximize",
                                load_if_exists=True, sampler=_sampler(optuna, cfg, 0), pruner=pruner)
    for stale in study.get_trials(deepcopy=False, states=(TrialState.RUNNING, TrialState.WAITING)):
        study.tell(stale.number, state=TrialState.FAIL)  # left by a killed run: rerun

    def finished() -> list:
        return study.get_trials(deepcopy=False, states=(TrialState.COMPLETE, TrialState.PRUNED))

    started = time.perf_counter()
    with EpisodePool(workers, backend, address) as pool:
        objective = Objective(split, pool, t.batch, workers)
        if "designed_value" not in study.user_attrs:  # the designed parameters, on the same split
            value, rows = objective(split.controllers[0].typed_configs()[0][1], t.objective)
            study.set_user_attr("designed_value", value)
            study.set_user_attr("designed_settled_share", settled_share(rows))
        designed = study.user_attrs["designed_value"]
        budget = t.trials * objective.steps_per_trial()

        def spent() -> int:  # trials finished, or env steps they ran
            done = finished()
            return len(done) if t.budget == "trials" else sum(tr.user_attrs.get("steps", 0) for tr in done)

        total = t.trials if t.budget == "trials" else budget
        bar = tqdm(total=total, initial=min(spent(), total), disable=not progress,
                   desc=f"tune {name}", unit="trial" if t.budget == "trials" else "step",
                   dynamic_ncols=True)
        try:
            while spent() < total:
                study = optuna.load_study(study_name=sname, storage=storage, pruner=pruner,
                                          sampler=_sampler(optuna, cfg, len(finished())))
                trial = study.ask()
                before = objective.steps_run
                value, rows = objective(suggested_config(name, trial, base), t.objective, trial)
                trial.set_user_attr("settled_share", settled_share(rows))
                trial.set_user_attr("episodes", len(rows))
                trial.set_user_attr("steps", objective.steps_run - before)
                pruned = trial.should_prune()
                study.tell(trial, None if pruned else value,
                           state=TrialState.PRUNED if pruned else TrialState.COMPLETE)
                bar.update(1 if t.budget == "trials" else objective.steps_run - before)
                bar.set_postfix(best=f"{study.best_value:.4f}", designed=f"{designed:.4f}")
        finally:
            bar.close()
    best = study.best_trial
    best_config = suggested_config(name, optuna.trial.FixedTrial(best.params), base)
    wall = time.perf_counter() - started
    doc = _document(cfg, name, study, best, best_config, objective.episodes_run, wall, origin,
                    sname, store, budget)
    out.parent.mkdir(parents=True, exist_ok=True)
    atomic_write(out, _HEADER.format(name=name) + yaml.safe_dump(doc, sort_keys=False))
    return doc


_HEADER = ("# pipealign tune's output for {name}: `params` is what a benchmark's `params: tuned`\n"
           "# reads (benchmarks/spec/config.py); `search` the search's choices; `study` its provenance.\n")


def settled_share(rows: list[dict]) -> float:
    """The share of episodes that settled every segment without a failure."""
    return float(np.mean([bool(r["success"]) for r in rows])) if rows else math.nan


def _document(cfg, name, study, best, best_config, episodes_run, wall, origin, sname, store,
              steps_budget: int) -> dict:
    from optuna.trial import TrialState

    t = cfg.tuning
    trials = study.get_trials(deepcopy=False)
    count = {s: sum(tr.state == s for tr in trials) for s in (TrialState.COMPLETE, TrialState.PRUNED,
                                                              TrialState.FAIL)}
    n_var = max(1, len(split_config(cfg, name).variants))
    per_trial = t.scenarios * n_var
    durations = [tr.duration.total_seconds() for tr in trials if tr.duration is not None
                 and tr.state in (TrialState.COMPLETE, TrialState.PRUNED)]

    return {
        "controller": name,
        "params": best_config.model_dump(mode="json", exclude_unset=True),
        "search": {k: (float(v) if isinstance(v, float) else v) for k, v in best.params.items()},
        "study": {
            "name": sname, "storage": str(Path(store) / f"{sname}.db"),
            "sampler": "TPE", "sampler_seed": t.sampler_seed, "startup_trials": t.startup_trials,
            "pruner": f"median (after {t.pruner_startup_trials} trials, per batch of {t.batch} "
                      "scenarios)",
            "objective": f"the mean over the tasks of each task's {t.objective} of the normalized "
                         "score (bound / settling time, or a tracking task's share of the "
                         "disturbance rejected; 0 when censored or failed) over its episodes "
                         "of the tuning split",
            "tuning_split": {"master_seed": t.master_seed, "scenarios": t.scenarios,
                             "radius_mm": t.radius_mm, "step_radius_mm": t.step_radius_mm,
                             "variants": n_var,
                             "evaluation_master_seed": cfg.scenarios.master_seed},
            "config": cfg.name, "split_config_hash": split_config(cfg, name).config_hash,
            "trials": t.trials, "trials_complete": count[TrialState.COMPLETE],
            "trials_pruned": count[TrialState.PRUNED], "trials_failed": count[TrialState.FAIL],
            "episode_budget": t.trials * per_trial,
            "episode_budget_note": f"{t.trials} trials x {t.scenarios} scenarios x {n_var} "
                                   "variant(s); pruned trials stop early",
            "episodes_run": int(sum(tr.user_attrs.get("episodes", 0) for tr in trials)),
            **({} if t.budget == "trials" else {
                "budget": "steps", "steps_budget": int(steps_budget),
                "steps_run": int(sum(tr.user_attrs.get("steps", 0) for tr in trials
                                     if tr.state in (TrialState.COMPLETE, TrialState.PRUNED))),
                "budget_note": "trials run until the executed env steps reach the budget (the "
                               "last trial finishes); a pruned trial counts what it ran"}),
            "episodes_run_this_session": episodes_run,
            "best_trial": best.number, "best_value": float(best.value),
            "best_settled_share": best.user_attrs["settled_share"],
            "designed_value": study.user_attrs["designed_value"],
            "designed_settled_share": study.user_attrs["designed_settled_share"],
            "trials_time_s": round(float(sum(durations)), 1),
            "wall_time_this_session_s": round(wall, 1),
            "git_commit": origin["git_commit"], "git_dirty": origin["git_dirty"],
            "command_line": origin["command_line"], "cpus": origin["cpus"],
        },
    }


def tune_command(args) -> int:
    """``pipealign tune``: load, tune, print the budget and the result."""
    overrides = list(args.set or [])
    cfg = load_bench_config(args.config, overrides)  # every error before any episode
    tunable(args.controller)
    folder = Path(args.config).resolve().parent
    sub = cfg.tuning.set if cfg.tuning and cfg.tuning.set else ""
    # A plugin's spec (module:Class, file.py:Class) writes under its class's name.
    stem = tunable(args.controller).name if ":" in args.controller else args.controller
    try:  # tuning.set is a checked name (config.py); a plugin class's own name is not
        path_name(stem)
    except ValueError as exc:
        raise ValueError(f"--controller {args.controller}: the tuned file's name: {exc}") from None
    out = Path(args.out) if args.out else folder / "tuned" / sub / f"{stem}.yaml"
    check_file(out, "--out" if args.out else "the tuned file")  # before the first trial
    check_folder(args.store, "--store")
    trials = args.trials or (cfg.tuning.trials if cfg.tuning else None)
    check_split(cfg, folder)
    n_var = max(1, len(split_config(cfg, args.controller).variants))
    print(f"tune {args.controller}: budget {trials} trials x {cfg.tuning.scenarios} scenarios x "
          f"{n_var} variant(s) = {trials * cfg.tuning.scenarios * n_var} episodes"
          + (" of executed env steps" if cfg.tuning.budget == "steps" else " (a cap on trials)")
          + f" (tuning split master seed {cfg.tuning.master_seed})")
    doc = tune(cfg, args.controller, Path(args.store), out, args.workers or cfg.run.workers,
               args.backend, args.address, args.trials, not args.no_progress,
               ["pipealign", *args.argv], folder)
    s = doc["study"]
    print(f"best {s['best_value']:.4f} (trial {s['best_trial']}; designed {s['designed_value']:.4f}), "
          f"settled {s['best_settled_share']:.0%}; {s['trials_complete']} complete, "
          f"{s['trials_pruned']} pruned; {s['wall_time_this_session_s']:.0f} s\n"
          f"params: {doc['params']}\nwrote {out}")
    return 0
