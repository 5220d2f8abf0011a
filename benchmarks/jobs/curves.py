"""A learned policy scored on a benchmark config's tuning split: the learning curve.

:class:`SplitScore` runs a policy, as saved at some point of its training, on the tuning split
of a benchmark config (``tune.split_config``: the split a classical controller is tuned on,
its tasks, env and metrics) and scores it with the tuner's objective (``tune.aggregate_score``,
the mean over tasks of each task's IQM of the normalized score). During training it gives the
learning curve (``learning_curve.csv``: environment steps, wall time, score) and, with
``curve.keep: best``, the checkpoint the run keeps (``curve_best/``: its best point, chosen on
the tuning split only); during a study (``learned_tuning.py``) its points feed the median pruner.
"""

from __future__ import annotations

import csv
import json
import shutil
import time
from pathlib import Path

import numpy as np
import torch
from stable_baselines3.common.callbacks import BaseCallback  # curves.py is imported lazily

from pipealign.benchmarks.jobs.tune import Objective, aggregate_score, settled_share, split_config
from pipealign.benchmarks.running.runner import EpisodePool
from pipealign.benchmarks.spec.config import BenchConfig, load_bench_config
from pipealign.benchmarks.spec.train_config import TrainConfig
from pipealign.controllers import controller_class
from pipealign.controllers.ppo import NORMALISATION, save_normalisation
from pipealign.envs.files import atomic_write

CURVE_COLUMNS = ["env_steps", "wall_s", "score", "settled_share", "episodes"]


class SplitScore:
    """A learned policy's score on ``bench``'s tuning split (its first ``scenarios`` scenarios)."""

    def __init__(self, bench: BenchConfig, algorithm: str, every: int, scenarios: int | None = None,
                 trial=None, keep_best: bool = False, residual=None):
        t = bench.tuning
        if t is None:
            raise ValueError(f"curve.config: {bench.name} has no tuning split")
        if scenarios is not None:
            fewer = t.model_copy(update={"scenarios": min(scenarios, t.scenarios)})
            bench = bench.model_copy(update={"tuning": fewer})
        self.bench, self.algorithm, self.every = bench, algorithm, every
        self.objective: Objective | None = None  # built with the first model (its config validates it)
        self.points: list[dict] = []
        self.seconds = 0.0  # spent scoring, not training
        self.trial, self.pruned = trial, False  # a study's trial: each point is reported to it
        self.keep_best = keep_best
        self.residual = residual  # a residual recipe's law: its models' folders name it
        self.best: dict | None = None  # the kept point (env_steps, score), with keep_best

    @classmethod
    def of(cls, cfg: TrainConfig) -> SplitScore:
        c = cfg.curve
        return cls(load_bench_config(c.config), cfg.controller, c.every, c.scenarios,
                   keep_best=c.keep == "best", residual=cfg.residual)

    def score(self, models_dir: Path, training_seed: int = 0) -> tuple[float, list[dict]]:
        """The objective of ``models_dir/seed<training_seed>``'s policy on the split."""
        base = {"models_dir": str(models_dir), "training_seed": training_seed}
        if self.objective is None:
            split = split_config(self.bench, self.algorithm, base)
            # In this process (the model folder is this run's); the bounds are solved once.
            self.objective = Objective(split, EpisodePool(1), batch=10**6, workers=1)
        config = controller_class(self.algorithm).Config(**base)
        rows: list[dict] = []
        for batch in self.objective.batches:
            rows += self.objective.scores(config, batch)
        return aggregate_score(rows, "iqm"), rows

    def score_model(self, model, folder: Path, keep: bool = False) -> tuple[float, list[dict]]:
        """Save ``model`` (and its training env's reward normalisation) under ``folder/seed0`` and
        score it; the saved files are removed unless ``keep``."""
        t0 = time.perf_counter()
        target = folder / "seed0"
        target.mkdir(parents=True, exist_ok=True)
        model.save(target / "model.zip")
        save_normalisation(model.get_vec_normalize_env(), target / NORMALISATION)  # never a pickle
        if self.residual is not None:
            law = {"residual": self.residual.model_dump(mode="json")}  # the entry reads its law here
            atomic_write(target / "config.json", json.dumps(law))
        # Loading the saved policy builds a network, which draws from torch's global generator,
        # the one the training samples its actions from (SAC its replay batches from numpy's): the
        # curve must observe the training, not shift its random streams.
        numpy_state = np.random.get_state()  # noqa: NPY002 (SB3 draws from the legacy global state)
        try:
            with torch.random.fork_rng(devices=[]):
                value, rows = self.score(folder)
        finally:
            np.random.set_state(numpy_state)  # noqa: NPY002
            if not keep:
                shutil.rmtree(folder, ignore_errors=True)
        self.seconds += time.perf_counter() - t0
        return value, rows

    def callback(self, out: Path):
        return _CurveCallback(self, Path(out))


class _CurveCallback(BaseCallback):
    """Every ``curve.every`` steps (and at the end) a point of the learning curve; with the
    curve's ``trial``, the point is reported to it and a pruned trial stops training."""

    def __init__(self, curve: SplitScore, out: Path):
        super().__init__()
        self.curve, self.out = curve, out
        self.next_at, self.t0 = curve.every, time.perf_counter()

    def point(self) -> float:
        """Score the model now: a point of the curve (and, with keep: best, maybe the kept one)."""
        steps, curve = int(self.num_timesteps), self.curve
        folder = self.out / "curve_models" / f"step{steps}"
        try:
            value, rows = curve.score_model(self.model, folder, keep=curve.keep_best)
            if curve.keep_best and (curve.best is None or value >= curve.best["score"]):  # ties: the later
                shutil.rmtree(self.out / "curve_best", ignore_errors=True)
                (folder / "seed0").rename(self.out / "curve_best")
                curve.best = {"env_steps": steps, "score": value}
        finally:
            shutil.rmtree(folder, ignore_errors=True)
        self.curve.points.append({"env_steps": steps, "wall_s": round(time.perf_counter() - self.t0, 1),
                                  "score": round(value, 6), "settled_share": round(settled_share(rows), 6),
                                  "episodes": len(rows)})
        write_curve(self.out, self.curve.points)
        return value

    def _on_training_start(self) -> None:
        # A resumed run's first point is the first multiple of ``every`` past its start (counting
        # from 0 it scored the same model once per multiple already passed).
        self.next_at = (int(self.model.num_timesteps) // self.curve.every + 1) * self.curve.every

    def _on_step(self) -> bool:
        # The training's last step comes before its last update: that point is the end's.
        if self.num_timesteps < self.next_at or self.num_timesteps >= self.model._total_timesteps:
            return True
        self.next_at += self.curve.every
        value = self.point()
        trial = self.curve.trial
        if trial is not None:
            trial.report(value, len(self.curve.points))
            if trial.should_prune():
                self.curve.pruned = True
                return False
        return True

    def _on_training_end(self) -> None:
        if not self.curve.pruned and (not self.curve.points
                                or self.curve.points[-1]["env_steps"] != self.num_timesteps):
            self.point()


def write_curve(out: Path, points: list[dict]) -> None:
    """``learning_curve.csv`` and ``learning_curve.png`` of a training run."""
    import io

    buf = io.StringIO()
    w = csv.DictWriter(buf, CURVE_COLUMNS, lineterminator="\n")
    w.writeheader()
    w.writerows(points)
    atomic_write(out / "learning_curve.csv", buf.getvalue())


def read_curve(folder: Path) -> list[dict]:
    """A run folder's learning curve (empty if it has none)."""
    path = Path(folder) / "learning_curve.csv"
    if not path.is_file():
        return []
    with path.open() as f:
        return [{k: float(v) for k, v in r.items()} for r in csv.DictReader(f)]


def curve_array(folders: list[Path]) -> tuple[np.ndarray, np.ndarray] | None:
    """(steps, scores per folder) of runs scored at the same steps; None if they were not."""
    curves = [read_curve(f) for f in folders]
    if not curves or not all(curves):
        return None
    steps = [tuple(p["env_steps"] for p in c) for c in curves]
    if len(set(steps)) != 1:
        return None
    return np.array(steps[0]), np.array([[p["score"] for p in c] for c in curves])
