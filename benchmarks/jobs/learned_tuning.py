"""Tuning a learned baseline's training recipe on a benchmark config's tuning split.

:func:`tune_recipe` is ``pipealign tune CONFIG --controller ppo|sac|recurrent_ppo --recipe
TRAIN_CONFIG``: an Optuna study (TPE, median pruning) over rl-baselines3-zoo's search space for
the algorithm plus the feature history ``k``. Each trial trains ``tuning.trial_steps`` from the
recipe with the trial's hyperparameters (training seed 0), reporting its score on the split's
first ``report_scenarios`` scenarios every ``report_every`` steps (``curves.SplitScore``) to
the pruner, and is scored on the whole tuning split, with the objective a classical
controller's trial has; the study stops once its trials have run ``tuning.budget_steps``
training steps (pruned ones counted at what they ran). The output (``tuned/<set>/<algorithm>.yaml``
beside CONFIG, ``kind: recipe``) holds the chosen hyperparameters as a recipe overlay (a
training config's ``tuned:`` reads it), the search's choices and the study's provenance, its
budget in environment steps and wall time. Deterministic as the classical study is: each
trial's sampler is seeded from ``(sampler_seed, trials finished)``; training on CPU with one
thread repeats on one machine.

``tune_command`` is the ``pipealign tune`` verb: a learned controller's study here, any other
controller's in ``tune.py``.
"""

from __future__ import annotations

import hashlib
import json
import time
from pathlib import Path

import numpy as np

from pipealign.benchmarks.jobs import tune as classical
from pipealign.benchmarks.jobs.tune import check_split, settled_share
from pipealign.benchmarks.spec.config import BenchConfig, load_bench_config
from pipealign.benchmarks.spec.train_config import TrainConfig, load_train_config
from pipealign.envs.files import atomic_write

#: The committed studies' histories: at least the training conditions' largest latency (4 steps)
#: plus one. A recipe's ``tuning.histories`` may offer others, 0 (memoryless) among them.
HISTORIES = (5, 8, 12)


def suggest_recipe(trial, algorithm: str, histories=HISTORIES) -> dict:
    """A trial's recipe overlay: rl-baselines3-zoo's search space for the algorithm (its
    ``hyperparams_opt.py``), trimmed to what an hour can explore, plus the feature history."""
    size = trial.suggest_categorical("net_arch", ["small", "medium"])
    arch = {"small": [64, 64], "medium": [128, 128]}[size]
    history = trial.suggest_categorical("history", list(histories))
    gamma = trial.suggest_categorical("gamma", [0.95, 0.98, 0.99, 0.995])
    lr = trial.suggest_float("learning_rate", 1e-4, 3e-3, log=True)
    if algorithm == "sac":
        train_freq = trial.suggest_categorical("train_freq", [1, 4, 8])
        return {"history": history, "sac": {
            "gamma": gamma, "learning_rate": lr, "net_arch": arch,
            "batch_size": trial.suggest_categorical("batch_size", [128, 256, 512]),
            "buffer_size": trial.suggest_categorical("buffer_size", [100_000, 300_000, 1_000_000]),
            "learning_starts": trial.suggest_categorical("learning_starts", [1000, 5000, 10000]),
            "train_freq": train_freq, "gradient_steps": train_freq,  # zoo's pairing
            "tau": trial.suggest_categorical("tau", [0.005, 0.01, 0.02]),
            "log_std_init": trial.suggest_float("log_std_init", -4.0, -1.0)}}
    return {"history": history, "ppo": {
        "gamma": gamma, "learning_rate": lr, "net_arch": arch,
        "batch_size": trial.suggest_categorical("batch_size", [64, 128, 256, 512]),
        "n_steps": trial.suggest_categorical("n_steps", [128, 256, 512, 1024]),
        "n_epochs": trial.suggest_categorical("n_epochs", [5, 10, 20]),
        "gae_lambda": trial.suggest_categorical("gae_lambda", [0.9, 0.95, 0.98]),
        "clip_range": trial.suggest_categorical("clip_range", [0.1, 0.2, 0.3]),
        "ent_coef": trial.suggest_float("ent_coef", 1e-8, 1e-2, log=True),
        "max_grad_norm": trial.suggest_categorical("max_grad_norm", [0.5, 1.0, 2.0]),
        "log_std_init": trial.suggest_float("log_std_init", -2.0, 0.0)}}


def recipe_params(recipe: TrainConfig) -> dict:
    """The recipe's own hyperparameters as the search's choices: the study's first trial, so it
    measures what the recipe scores at the trial's length and the best is no worse. A value the
    search cannot take goes to the nearest it can (PPO's entropy coefficient 0 to the log
    range's floor; the shipped recipes' other values are all choices)."""
    h = recipe.sac_ if recipe.algorithm == "sac" else recipe.ppo_
    trial = _Nearest()
    suggest_recipe(trial, recipe.algorithm, _histories(recipe))  # the search's choices and ranges
    wanted = {"net_arch": {(64, 64): "small", (128, 128): "medium"}.get(tuple(h.net_arch), "small"),
              "history": recipe.history, **{k: getattr(h, k) for k in trial.space
                                            if k not in ("net_arch", "history")}}
    return {k: trial.nearest(k, v) for k, v in wanted.items()}


class _Nearest:
    """Records the search space as ``suggest_recipe`` asks it, and snaps a value into it."""

    def __init__(self):
        self.space: dict = {}

    def suggest_categorical(self, name, choices):
        self.space[name] = ("choice", list(choices))
        return choices[0]

    def suggest_float(self, name, low, high, log=False):
        self.space[name] = ("range", (low, high))
        return low

    def nearest(self, name: str, value):
        kind, domain = self.space[name]
        if kind == "range":
            return min(max(float(value), domain[0]), domain[1])
        if value in domain:
            return value
        numbers = [c for c in domain if isinstance(c, int | float)]
        return min(numbers, key=lambda c: abs(c - value)) if numbers else domain[0]


def _histories(recipe: TrainConfig) -> tuple[int, ...]:
    return tuple(recipe.tuning.histories) if recipe.tuning is not None else HISTORIES


def recipe_with(recipe: TrainConfig, overlay: dict, steps: int | None = None) -> TrainConfig:
    doc = recipe.model_dump(mode="json", exclude_unset=True)
    for key, value in overlay.items():
        doc[key] = {**doc.get(key, {}), **value} if isinstance(value, dict) else value
    if steps is not None:
        doc["train"] = {**doc.get("train", {}), "total_timesteps": steps}
    doc.pop("curve", None)  # a trial's curve is the pruner's
    return TrainConfig.model_validate(doc)


#: TrainConfig's fields newer than the committed studies, at the value that trains as before:
#: left out of a study's identity so that a study made before them keeps its name (resumes).
NEWER_DEFAULTS = {("train", "torch_threads"): 1, ("period_feature",): False,
                  ("randomisation", "families"): [], ("residual",): None,
                  ("tuning", "seeds_per_trial"): 1, ("tuning", "histories"): list(HISTORIES)}


def drop_newer_defaults(identity: dict) -> dict:
    """``identity`` (a recipe's ``model_dump``) without :data:`NEWER_DEFAULTS` where they hold."""
    for path, unset in NEWER_DEFAULTS.items():
        node = identity
        for key in path[:-1]:
            node = node.get(key) if isinstance(node, dict) else None
        if isinstance(node, dict) and node.get(path[-1], unset) == unset:
            node.pop(path[-1], None)
    return identity


def recipe_study_name(bench: BenchConfig, recipe: TrainConfig) -> str:
    """``<config>-<algorithm>-<digest>``: the study's identity, what changes a trial's value or
    the sampler's path (not the budget: a larger one extends the study; not a newer field at the
    value that trains as before, :data:`NEWER_DEFAULTS`)."""
    identity = recipe.model_dump(mode="json")
    identity["tuning"] = {k: v for k, v in identity["tuning"].items() if k != "budget_steps"}
    drop_newer_defaults(identity)
    doc = {"bench": bench.config_hash, "tuning": bench.tuning.model_dump(mode="json"),
           "recipe": identity, "algorithm": recipe.algorithm}
    digest = hashlib.sha256(json.dumps(doc, sort_keys=True).encode()).hexdigest()[:10]
    return f"{bench.name}-{recipe.algorithm}-{digest}"


def tune_recipe(bench: BenchConfig, recipe: TrainConfig, recipe_path: str, store: Path, out: Path,
                argv: list[str] = (), progress: bool = True) -> dict:
    """Run (or resume) the study of ``recipe``'s algorithm on ``bench``'s tuning split (the
    module's docstring); write ``out``; return the document written."""
    import optuna
    import yaml
    from optuna.trial import TrialState

    from pipealign.benchmarks.jobs.curves import SplitScore  # SB3's callbacks: torch
    from pipealign.benchmarks.jobs.training import train
    from pipealign.benchmarks.running.provenance import provenance

    t = recipe.tuning
    if t is None:
        raise ValueError(f"--recipe {recipe_path}: no tuning section (budget_steps, trial_steps)")
    origin = provenance(list(argv))
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    algorithm = recipe.algorithm
    sname = recipe_study_name(bench, recipe)
    store = Path(store)
    store.mkdir(parents=True, exist_ok=True)
    storage = optuna.storages.RDBStorage(f"sqlite:///{(store / f'{sname}.db').resolve()}")
    pruner = optuna.pruners.MedianPruner(n_startup_trials=t.pruner_startup_trials, n_warmup_steps=0)

    def sampler(finished: int):
        seed = int(np.random.SeedSequence([t.sampler_seed, finished]).generate_state(1)[0])
        return optuna.samplers.TPESampler(seed=seed, n_startup_trials=t.startup_trials)

    study = optuna.create_study(study_name=sname, storage=storage, direction="maximize",
                                load_if_exists=True, sampler=sampler(0), pruner=pruner)
    for stale in study.get_trials(deepcopy=False, states=(TrialState.RUNNING, TrialState.WAITING)):
        study.tell(stale.number, state=TrialState.FAIL)  # left by a killed run: rerun
    if not study.trials:
        study.enqueue_trial(recipe_params(recipe))  # trial 0: the recipe as it is

    def finished():
        return study.get_trials(deepcopy=False, states=(TrialState.COMPLETE, TrialState.PRUNED))

    def spent() -> int:  # a failed trial counts what it was given: a study that fails ends
        return sum(tr.user_attrs.get("steps", 0) for tr in study.get_trials(deepcopy=False))

    full = SplitScore(bench, recipe.controller, every=10**12, residual=recipe.residual)
    started = time.perf_counter()
    while spent() < t.budget_steps:
        study = optuna.load_study(study_name=sname, storage=storage, pruner=pruner,
                                  sampler=sampler(len(finished())))
        trial = study.ask()
        cfg = recipe_with(recipe, suggest_recipe(trial, algorithm, _histories(recipe)), t.trial_steps)
        folder = store / sname / f"trial{trial.number}"
        early = SplitScore(bench, recipe.controller, t.report_every, t.report_scenarios, trial=trial,
                           residual=recipe.residual)
        records = []
        try:  # seed 0 under the pruner's eye; the others only if it was not pruned
            for seed in range(t.seeds_per_trial):
                records.append(train(cfg, folder / f"seed{seed}", seed, progress=False,
                                     curve=early if seed == 0 else None))
                if early.pruned:
                    break
        except Exception as exc:  # a diverging recipe (NaN in the networks): recorded, not fatal
            trial.set_user_attr("steps", t.trial_steps * t.seeds_per_trial)
            trial.set_user_attr("error", f"{type(exc).__name__}: {exc}"[:300])
            study.tell(trial, state=TrialState.FAIL)
            print(f"trial {trial.number}: failed ({type(exc).__name__}: {exc})", flush=True)
            continue
        trial.set_user_attr("steps", sum(r["env_steps"] for r in records))
        trial.set_user_attr("training_s", round(sum(r["training_time_s"] for r in records), 1))
        if early.pruned:
            study.tell(trial, state=TrialState.PRUNED)
        else:  # the mean over the trial's seeds, each scored on the whole split
            scored = [full.score(folder, seed) for seed in range(t.seeds_per_trial)]
            value = float(np.mean([v for v, _ in scored]))
            rows = [r for _, seed_rows in scored for r in seed_rows]
            trial.set_user_attr("seed_values", [round(v, 6) for v, _ in scored])
            trial.set_user_attr("settled_share", settled_share(rows))
            trial.set_user_attr("episodes", len(rows))
            study.tell(trial, value)
        if progress:
            print(f"trial {trial.number}: {sum(r['env_steps'] for r in records)} steps, "
                  f"{study.trials[-1].state.name.lower()}, spent {spent()} of {t.budget_steps}", flush=True)
    best = study.best_trial
    overlay = suggest_recipe(optuna.trial.FixedTrial(best.params), algorithm, _histories(recipe))
    trials = study.get_trials(deepcopy=False)
    count = {s.name.lower(): sum(tr.state == s for tr in trials)
             for s in (TrialState.COMPLETE, TrialState.PRUNED, TrialState.FAIL)}
    seconds = sum(tr.duration.total_seconds() for tr in finished() if tr.duration is not None)
    out_doc = {
        "kind": "recipe", "algorithm": algorithm, "controller": algorithm, "recipe": recipe_path,
        "params": overlay,
        "search": {k: (float(v) if isinstance(v, float) else v) for k, v in best.params.items()},
        "study": {
            "name": sname, "storage": str(store / f"{sname}.db"), "sampler": "TPE",
            "sampler_seed": t.sampler_seed, "startup_trials": t.startup_trials,
            "pruner": f"median (after {t.pruner_startup_trials} trials), on the score of the split's "
                      f"first {t.report_scenarios} scenarios every {t.report_every} steps",
            "objective": "the mean over the tuning split's tasks of each task's IQM of the "
                         "normalized score, as for the classical controllers",
            "config": bench.name, "tuning_split": {"master_seed": bench.tuning.master_seed,
                                                   "scenarios": bench.tuning.scenarios},
            "budget_steps": t.budget_steps, "trial_steps": t.trial_steps,
            "seeds_per_trial": t.seeds_per_trial, "histories": list(_histories(recipe)),
            "steps_run": spent(), "trials": len(finished()), **{f"trials_{k}": v for k, v in count.items()},
            "trials_time_s": round(seconds, 1),
            "wall_time_this_session_s": round(time.perf_counter() - started, 1),
            "recipe_value": _recipe_value(study),
            "best_trial": best.number, "best_value": float(best.value),
            "best_settled_share": best.user_attrs.get("settled_share"),
            "git_commit": origin["git_commit"], "git_dirty": origin["git_dirty"],
            "command_line": origin["command_line"], "cpus": origin["cpus"],
        },
    }
    out.parent.mkdir(parents=True, exist_ok=True)
    atomic_write(out, f"# pipealign tune's output for the {algorithm} recipe: a training config's "
                 "`tuned:` lays `params` over its recipe\n" + yaml.safe_dump(out_doc, sort_keys=False))
    return out_doc


def _recipe_value(study) -> float | None:
    """The first trial's value: the recipe's own hyperparameters (None if it did not complete)."""
    from optuna.trial import TrialState

    first = next((t for t in study.trials if t.number == 0), None)
    return float(first.value) if first is not None and first.state == TrialState.COMPLETE else None


def tune_command(args) -> int:
    """``pipealign tune``: a learned controller's recipe here, any other's in ``tune.py``."""
    learned = args.controller in _learned_names()
    if not learned and not args.recipe:
        return classical.tune_command(args)
    cfg = load_bench_config(args.config, list(args.set or []))  # every error before any episode
    return _tune_recipe_command(args, cfg, learned)


def _learned_names() -> list[str]:
    from pipealign.controllers import REGISTRY
    from pipealign.controllers.ppo import LearnedController

    return [n for n, c in REGISTRY.items() if issubclass(c, LearnedController)]


def _tune_recipe_command(args, cfg: BenchConfig, learned: bool) -> int:
    """``pipealign tune CONFIG --controller ppo|sac|recurrent_ppo --recipe TRAIN_CONFIG``."""
    if not learned:
        raise ValueError(f"--recipe: tunes a learned controller ({', '.join(_learned_names())}), "
                         f"and {args.controller!r} is not one")
    if not args.recipe:
        raise ValueError(f"--controller {args.controller}: a learned controller is tuned through its "
                         "training recipe: give --recipe TRAIN_CONFIG (with a tuning section)")
    recipe = load_train_config(args.recipe)
    if recipe.algorithm != args.controller:
        raise ValueError(f"--recipe {args.recipe}: trains {recipe.algorithm!r}, not {args.controller!r}")
    folder = Path(args.config).resolve().parent
    check_split(cfg, folder)
    sub = cfg.tuning.set or ""
    out = Path(args.out) if args.out else folder / "tuned" / sub / f"{args.controller}.yaml"
    t = recipe.tuning
    if t is None:  # before anything is printed or built
        raise ValueError(f"--recipe {args.recipe}: no tuning section (budget_steps, trial_steps)")
    print(f"tune {args.controller}'s recipe {args.recipe}: budget {t.budget_steps} training steps, "
          f"{t.trial_steps} a trial, scored on {cfg.name}'s tuning split (master seed "
          f"{cfg.tuning.master_seed})", flush=True)
    doc = tune_recipe(cfg, recipe, args.recipe, Path(args.store), out, ["pipealign", *args.argv],
                      not args.no_progress)
    s = doc["study"]
    print(f"best {s['best_value']:.4f} (trial {s['best_trial']}); {s['trials_complete']} complete, "
          f"{s['trials_pruned']} pruned; {s['steps_run']} steps in {s['wall_time_this_session_s']:.0f} s\n"
          f"params: {doc['params']}\nwrote {out}")
    return 0
