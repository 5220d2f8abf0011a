"""Benchmark configs: one pydantic schema (``BenchConfig``), read by ``loading.py`` from small
YAML parts and validated on load; every error names the field."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Literal

import yaml
from pydantic import BaseModel, ConfigDict, Field, PrivateAttr, ValidationError, model_validator

from pipealign.controllers import ControllerConfig, controller_class
from pipealign.controllers.registry import is_spec, source_digest
from pipealign.envs.config import EnvConfig, refuse_non_finite
from pipealign.envs.world.conditions import Conditions
from pipealign.envs.world.lens import TruthLens

from .loading import apply_set, first_error, load_validated  # noqa: F401 (the schema's API)
from .names import PathName, path_name
from .packaged import CONFIGS, config_path

#: The most scenarios a config may draw (``scenarios.n``, ``noisy_runs``, ``tuning.scenarios``):
#: 10,000, a hundred times the largest shipped config's, hours of episodes per controller; a
#: dry run of it answers in seconds (100,000 took 50 s on the project's 2-core box).
MAX_SCENARIOS = 10_000
#: The most tuning trials, bootstrap resamples and training seeds a config may ask for.
MAX_TRIALS, MAX_BOOTSTRAP, MAX_SEEDS = 10_000, 100_000, 1_000


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


class ScenarioSpec(_Strict):
    """Which scenarios every controller faces.

    ``paper``: the paper's experiment, once without sensor noise and ``noisy_runs`` times with
    seeded noise. ``random``: ``n`` random offsets with a step disturbance each.
    """

    kind: Literal["paper", "random"] = "paper"
    noisy_runs: int = Field(0, ge=0, le=MAX_SCENARIOS - 1)
    n: int = Field(10, ge=1, le=MAX_SCENARIOS)
    master_seed: int = Field(2026, ge=0)
    radius_mm: float = Field(300.0, gt=0)
    step_radius_mm: float = Field(200.0, ge=0)


class ControllerSpec(_Strict):
    """A controller of the comparison. ``training_seeds`` (learned controllers only): one
    episode per scenario and seed, each with ``config.training_seed`` set to the seed.

    ``params``: ``designed`` (the controller's own defaults and ``config``) or ``tuned``: the
    parameters of ``tuned/<name>.yaml`` beside the config file (``pipealign tune``'s output,
    ``benchmarks/jobs/tune.py``), with ``config`` on top; the row's label defaults to
    ``<name>.tuned``. ``load_bench_config`` resolves them and sets ``tuned_from`` (that file,
    relative to the config's folder), so a row always says where its parameters came from."""

    name: str
    label: PathName | None = None
    config: dict = {}
    training_seeds: list[int] = Field([], max_length=MAX_SEEDS)
    params: Literal["designed", "tuned"] = "designed"
    tuned_set: PathName | None = Field(None, description="read tuned/<tuned_set>/<name>.yaml")
    tuned_from: str | None = None
    _typed: list[tuple[int, ControllerConfig]] = PrivateAttr(default_factory=list)

    def seeded_configs(self) -> list[tuple[int, dict]]:
        """(training seed, controller config) pairs; seed 0 alone for an untrained controller."""
        if not self.training_seeds:
            return [(0, self.config)]
        return [(s, {**self.config, "training_seed": s}) for s in self.training_seeds]

    def typed_configs(self) -> list[tuple[int, ControllerConfig]]:
        """(training seed, the controller's own ``Config``), validated once with the bench config."""
        return self._typed

    @property
    def short_name(self) -> str:
        """The name a row, a label and a tuned file use: a plugin's spec stands for its class's
        ``name`` (``controllers/registry.py``)."""
        return controller_class(self.name).name if is_spec(self.name) else self.name

    @property
    def key(self) -> str:
        base = self.short_name
        return self.label or (f"{base}.tuned" if self.params == "tuned" else base)


class Variant(_Strict):
    """A point of a robustness sweep or a task of a suite: env overrides and faults for every
    scenario, the lens rendering its frames (``envs/world/lens.py``), ``conditions`` drawn per
    scenario (``envs/world/conditions.py``). ``score``: ``settling`` (bound over settling time)
    or ``tracking`` (``episodes.tracking_score``, for disturbances that never stop)."""

    label: PathName
    purpose: str | None = Field(None, description="why the task is in the suite (reports)")
    kept_because: str | None = Field(None, description="why the task stays if it separates "
                                     "no pair of controllers (the suite's leaderboard)")
    env: dict = {}
    faults: list[dict] = []
    truth_lens: TruthLens | None = None
    conditions: Conditions | None = None
    score: Literal["settling", "tracking"] = "settling"
    band_mm: float | None = Field(None, gt=0, description="this task's settling band (a precision "
                                  "task's); None: metrics.band_mm")
    # What the verdicts read (the suite's tables); no episode depends on them.
    role: Literal["scored", "diagnostic"] = Field(
        "scored", description="diagnostic: reported, but left out of the aggregate (a task "
        "decided by construction for some entries)")
    practical_difference: float = Field(
        0.02, gt=0.0, le=1.0, description="the smallest score difference that matters: a "
        "significant pair is practically different only when its interval lies beyond it, "
        "equivalent when its interval lies within it")
    practical_difference_reason: str | None = Field(
        None, description="why that margin (the suite's leaderboard)")


#: A variant's fields that only the verdicts read: not in the config hash, not in the record
#: when unset, and prose to ``pipealign reproduce``'s staleness (no episode or tuning reads them).
VERDICT_FIELDS = {"purpose": None, "kept_because": None, "role": "scored",
                  "practical_difference": 0.02, "practical_difference_reason": None}


class MetricsSpec(_Strict):
    """How episodes are scored (``benchmarks/analysis/episodes.py``): the settling band; how long the
    error must then stay in it (``dwell_s``: otherwise censored); the steady-state window at a
    segment's end; the transient left out of the tracking metrics after each segment's start.
    The defaults are the ``lunette`` rig's; a rig with other segments has its own
    (:data:`RIG_METRICS`), and a config's own values win."""

    band_mm: float = Field(1.0, gt=0)
    dwell_s: float = Field(1.0, ge=0)
    steady_window_s: float = Field(1.0, gt=0)
    transient_s: float = Field(4.0, ge=0)


# The windows that fit each rig's segments. The lunette's 6 s segments keep MetricsSpec's
# defaults (1 s dwell and window, a sixth of a segment; 4 s transient); the seed rig's 0.5 s
# segments get 0.1 s (a fifth) for both and half a segment of transient: a 1 s window would
# average its whole transient, a 1 s dwell censor every episode.
RIG_METRICS: dict[str, dict] = {"seed": {"dwell_s": 0.1, "steady_window_s": 0.1, "transient_s": 0.25}}


class Fig7Spec(_Strict):
    """Compare a controller's noiseless run of the paper's scenario with the paper's Fig. 7,
    digitized (``docs/fig7_digitized.csv``; ``benchmarks/reports/fig7.py``): the measured centre per
    axis, the RMS difference over the digitized samples outside ``left_out_s``, where the
    figure's steep line right after each jump was read tens of mm off (``docs/seed.md``)."""

    controller: str = Field(description="the label of the controller compared")
    left_out_s: list[tuple[float, float]] = [(0.0, 0.04), (0.49, 0.54)]


class RunSpec(_Strict):
    """How to run and report (none of it changes an episode, so none of it enters the hash but
    the bootstrap settings). ``trajectories``: ``all`` episodes' arrays in trajectories.npz, or
    only the ``first`` scenario's (for sets of hundreds of episodes, whose full trajectories
    stay in the episode store), or ``inspect``: the first scenario's first replicate (one training
    seed of a learned entry), the worst episodes (up to ``report.INSPECT_PER_CELL``) of each
    task x entry that failed or left a segment unsettled, and each entry's best and worst episode
    on each task (what a reader needs to inspect a headline failure)."""

    workers: int = Field(1, ge=1, le=64)
    trajectories: Literal["all", "first", "inspect"] = "all"
    baseline: str | None = None
    bootstrap_samples: int = Field(2000, ge=100, le=MAX_BOOTSTRAP)
    seed: int = Field(0, ge=0, description="statistics' bootstrap stream")
    report: Literal["standard", "suite"] = Field("standard", description="suite: the variants "
                                                 "are tasks (benchmarks/analysis/suite.py's tables)")
    call_timeout_s: float = Field(10.0, gt=0, le=3600, description="the wall-time limit of one "
                                  "controller call (act, teach; building it: 10 times): a call "
                                  "past it fails its episode (benchmarks/running/episode.py)")


class TuningSpec(_Strict):
    """The tuning split of ``pipealign tune`` (``benchmarks/jobs/tune.py``): ``scenarios`` random
    offsets and steps drawn from ``master_seed``, which must differ from the evaluation split's
    (``scenarios.master_seed``) so no evaluation scenario is tuned on; run in batches of
    ``batch`` scenarios, the running objective reported after each (the median pruner's steps).
    ``trials`` x ``scenarios`` is the episode budget, the same for every controller: a cap on
    finished trials (``budget: trials``) or, honestly, executed env steps (``budget: steps``).
    ``sampler_seed`` seeds the TPE sampler, ``startup_trials`` of which are random. The
    objective (``benchmarks/jobs/tune.py``) is the mean over tasks of each task's IQM of the
    episodes' normalized scores, as the suite's aggregate, or of their mean (``objective:
    mean``), under which a censored episode can never fall in the trimmed quarter."""

    master_seed: int = Field(ge=0)
    scenarios: int = Field(24, ge=1, le=MAX_SCENARIOS)
    batch: int = Field(6, ge=1, le=MAX_SCENARIOS)
    radius_mm: float = Field(300.0, gt=0)
    step_radius_mm: float = Field(200.0, ge=0)
    trials: int = Field(40, ge=1, le=MAX_TRIALS)
    budget: Literal["trials", "steps"] = Field(
        "trials", description="trials: stop after `trials` finished trials, pruned ones having "
        "stopped early (a cap); steps: run trials until the executed env steps reach `trials` "
        "full trials' worth, a pruned trial counted at what it ran (the same budget for all)")
    sampler_seed: int = Field(0, ge=0)
    startup_trials: int = Field(10, ge=1, le=MAX_TRIALS)
    pruner_startup_trials: int = Field(5, ge=0, le=MAX_TRIALS,
                                       description="trials before any is pruned")
    objective: Literal["iqm", "mean"] = Field("iqm", description="iqm: the mean of the tasks' "
                                              "IQMs, the suite's aggregate; mean: every censoring counts")
    variants: list[str] | None = Field(None, description="the labels of the variants (tasks) "
                                       "tuned on; None: all")
    env: dict = Field({}, description="overrides of the split's env, e.g. {sensing: fast}")
    set: PathName | None = Field(None, description="write tuned/<set>/<controller>.yaml, which a "
                            "controller with params: tuned and tuned_set: <set> reads")


class BenchConfig(_Strict):
    """A benchmark: the env, the scenarios every controller faces, the controllers, variants.
    ``tuning``: the split ``pipealign tune`` tunes on (changes no episode of the benchmark)."""

    name: PathName
    env: EnvConfig = EnvConfig()
    scenarios: ScenarioSpec = ScenarioSpec()
    controllers: list[ControllerSpec]
    variants: list[Variant] = []
    metrics: MetricsSpec = MetricsSpec()
    run: RunSpec = RunSpec()
    fig7: Fig7Spec | None = None
    tuning: TuningSpec | None = None
    _variant_envs: dict[str, EnvConfig] = PrivateAttr(default_factory=dict)
    _folder: Path | None = PrivateAttr(None)  # where it was loaded from: its tuned/ files
    _hash_of: tuple[int, str] | None = PrivateAttr(None)  # (id of the object, its config_hash)

    def tuned_file(self, spec: ControllerSpec) -> Path | None:
        """The tuned file an entry's parameters came from (``tuned_from``, beside the config it
        was loaded from; the package's ``configs/`` for a config rebuilt from a run.json), if it
        is there."""
        if spec.tuned_from is None:
            return None
        path = (self._folder or CONFIGS) / spec.tuned_from
        return path if path.is_file() else None

    @model_validator(mode="before")
    @classmethod
    def _rig_metrics(cls, data):
        """The metric windows of the env's rig (:data:`RIG_METRICS`) where the config sets none."""
        if not isinstance(data, dict):
            return data
        env = data.get("env")
        preset = (env.preset if isinstance(env, EnvConfig) else
                  (env or {}).get("preset", "lunette") if isinstance(env or {}, dict) else None)
        rig = RIG_METRICS.get(preset) if isinstance(preset, str) else None  # else: the schema's error
        metrics = data.get("metrics", {})
        if rig is None or not isinstance(metrics, dict):
            return data
        return {**data, "metrics": {**rig, **metrics}}

    @model_validator(mode="after")
    def _check(self):
        if not self.controllers:
            raise ValueError("controllers: at least one")
        classes = []
        for i, c in enumerate(self.controllers):
            try:
                classes.append(controller_class(c.name))
            except ValueError as exc:
                raise ValueError(f"controllers.{i}.name: {exc}") from None
        keys = [c.key for c in self.controllers]
        for i, (c, key) in enumerate(zip(self.controllers, keys, strict=True)):
            try:  # a key names folders of the episode store and files of the report
                path_name(key)
            except ValueError as exc:  # a plugin class's own name is the key without a label
                field = "label" if c.label else "name"
                raise ValueError(f"controllers.{i}.{field}: the row's label: {exc}") from None
        if len(set(keys)) != len(keys):
            raise ValueError(f"controllers: labels must be unique, got {keys}")
        for i, (c, cls) in enumerate(zip(self.controllers, classes, strict=True)):
            if c.params == "tuned" and c.tuned_from is None:
                raise ValueError(f"controllers.{i}.params: tuned parameters are read by "
                                 "load_bench_config from tuned/<name>.yaml beside the config")
            if c.training_seeds and "training_seed" not in cls.Config.model_fields:
                raise ValueError(f"controllers.{i}.training_seeds: {c.name!r} is not a trained "
                                 "controller (it has no training_seed)")
            if len(set(c.training_seeds)) != len(c.training_seeds):
                raise ValueError(f"controllers.{i}.training_seeds: repeated seeds {c.training_seeds}")
            typed = []
            for seed, config in c.seeded_configs():
                try:
                    typed.append((seed, cls.Config(**config)))
                except ValidationError as exc:
                    raise ValueError(first_error(f"controllers.{i}.config", exc)) from None
            c._typed = typed
        if len({v.label for v in self.variants}) != len(self.variants):
            raise ValueError(f"variants: labels must be unique, got {[v.label for v in self.variants]}")
        base = self.env.model_dump(mode="json")
        for i, v in enumerate(self.variants):
            try:
                self._variant_envs[v.label] = EnvConfig.model_validate({**base, **v.env})
            except ValidationError as exc:
                raise ValueError(first_error(f"variants.{i}.env", exc)) from None
        unity = self.env.backend == "unity" or any(v.env.get("backend") == "unity"
                                                   for v in self.variants)
        if unity and self.run.workers > 1:
            raise ValueError("run.workers: the unity backend drives one shared simulator "
                             f"(its rig is the same for every client): use 1, got {self.run.workers}")
        if self.run.baseline is not None and self.run.baseline not in keys:
            raise ValueError(f"run.baseline: {self.run.baseline!r} is not one of {keys}")
        labels = [v.label for v in self.variants]
        unknown = [x for x in (self.tuning.variants or []) if x not in labels] if self.tuning else []
        if unknown:
            raise ValueError(f"tuning.variants: {unknown} are not variants of the config ({labels})")
        if self.tuning is not None and self.tuning.master_seed == self.scenarios.master_seed:
            raise ValueError(f"tuning.master_seed: must differ from the evaluation split's "
                             f"scenarios.master_seed ({self.scenarios.master_seed}): no "
                             "evaluation scenario may be tuned on")
        if self.fig7 is not None:
            if self.fig7.controller not in keys:
                raise ValueError(f"fig7.controller: {self.fig7.controller!r} is not one of {keys}")
            if self.scenarios.kind != "paper":
                raise ValueError("fig7: Fig. 7 is the paper's scenario: it needs scenarios.kind "
                                 f"'paper', got {self.scenarios.kind!r}")
        return self

    def variant_env(self, variant: Variant) -> EnvConfig:
        """The env a variant runs: the bench's env with the variant's overrides, validated."""
        return self._variant_envs.get(variant.label, self.env) if self.variants else self.env

    def band_mm(self, variant: str) -> float:
        """The settling band of the task labelled ``variant`` (its own, else ``metrics.band_mm``)."""
        own = next((v.band_mm for v in self.variants if v.label == variant), None)
        return self.metrics.band_mm if own is None else own

    def record(self) -> dict:
        """The resolved config as run.json records it (without ``fig7``, ``tuning`` and a
        controller's ``params``/``tuned_from`` where unset, as before those fields)."""
        doc = self.model_dump(mode="json", exclude={k for k in ("fig7", "tuning")
                                                    if getattr(self, k) is None})
        _drop_designed(doc)
        _drop_unset_variant_fields(doc)
        if doc["run"]["call_timeout_s"] == RunSpec.model_fields["call_timeout_s"].default:
            del doc["run"]["call_timeout_s"]  # run.json as before the field
        return doc

    @property
    def config_hash(self) -> str:
        # Computed once per object: a dry run of 100,000 scenarios asks it per episode. A
        # model_copy carries the cache but is another object, so it computes its own.
        if self._hash_of is None or self._hash_of[0] != id(self):
            self._hash_of = (id(self), self._content_hash())
        return self._hash_of[1]

    def _content_hash(self) -> str:
        # fig7 only reports and tuning is pipealign tune's: neither changes an episode.
        doc = self.model_dump(mode="json", exclude={"run": {"workers", "trajectories", "report",
                                                            "call_timeout_s"},
                                                    "fig7": True, "tuning": True})
        _drop_designed(doc)
        for v in doc["variants"]:
            for key in VERDICT_FIELDS:  # what the verdicts read: no episode changes
                v.pop(key, None)
        _drop_unset_variant_fields(doc)
        _drop_unset_realism(doc)
        # A plugin's episodes depend on its code, which its name does not pin: its source's
        # digest enters the hash (an edited file reruns; pipealign's own are the version's).
        classes = {c.name: controller_class(c.name) for c in self.controllers}
        sources = {n: source_digest(k) for n, k in classes.items()
                   if not getattr(k, "wrapped", k).__module__.startswith("pipealign.")}
        if sources:
            doc["plugin_sources"] = sources
        return hashlib.sha256(json.dumps(doc, sort_keys=True).encode()).hexdigest()[:16]


def _drop_unset_variant_fields(doc: dict) -> None:
    """Variants' unset newer fields, so a config without them records and hashes as before."""
    for v in doc["variants"]:
        for key, unset in (("truth_lens", None), ("conditions", None), ("score", "settling"),
                           ("band_mm", None), *VERDICT_FIELDS.items()):
            if key in v and v[key] == unset:
                del v[key]
        if isinstance(v.get("conditions"), dict) and v["conditions"].get("noise_scale", 0) is None:
            del v["conditions"]["noise_scale"]  # newer than the configs that do not set it
    if doc.get("run", {}).get("report") == "standard":
        del doc["run"]["report"]


def _drop_designed(doc: dict) -> None:
    """A controller with its designed parameters records and hashes as before ``params``."""
    for c in doc["controllers"]:
        if c["tuned_set"] is None:
            del c["tuned_set"]
        if c["params"] == "designed" and c["tuned_from"] is None:
            del c["params"], c["tuned_from"]


def _drop_unset_realism(doc) -> None:
    """Remove ``render.realism: None`` wherever an env config sits in ``doc``: a config without
    realism hashes as before the field existed."""
    if isinstance(doc, dict):
        render = doc.get("render")
        if isinstance(render, dict) and render.get("realism", 0) is None:
            del render["realism"]
        for value in doc.values():
            _drop_unset_realism(value)
    elif isinstance(doc, list):
        for value in doc:
            _drop_unset_realism(value)


def load_bench_config(path: str | Path, overrides: list[str] = ()) -> BenchConfig:
    """Read, compose, override and validate a benchmark config (ValueError naming the field);
    a controller with ``params: tuned`` gets the parameters of ``tuned/<name>.yaml`` beside it,
    and ``keep_variants: [label, ...]`` keeps those of the (included) variants, in that order."""
    cfg = load_validated(BenchConfig, path, overrides, lambda doc, folder: _finite(
        _resolve_tuned(_keep_variants(doc), folder)))
    cfg._folder = config_path(path).resolve().parent  # a packaged config's name: the package's
    return cfg


def _finite(doc: dict) -> dict:
    """``doc``, if no number in it is infinite or NaN: the schema's own models refuse them, and
    this reaches what they hold as plain mappings (a variant's env and faults, a controller's
    config) and the models that allow infinity by default (a fault's duration)."""
    refuse_non_finite(doc)
    return doc


def _keep_variants(doc: dict) -> dict:
    """``keep_variants``: a config that runs some of an included config's tasks names them
    instead of copying their definitions (the copy could drift from the original's seeds); the
    result is the config that lists those variants, and hashes as it."""
    keep = doc.get("keep_variants")
    if keep is None:
        return doc
    doc = {k: v for k, v in doc.items() if k != "keep_variants"}
    labels = [v.get("label") for v in doc.get("variants") or [] if isinstance(v, dict)]
    if not isinstance(keep, list) or not keep:
        raise ValueError("keep_variants: a list of variant labels")
    unknown = [k for k in keep if k not in labels]
    if unknown:
        raise ValueError(f"keep_variants: no variant {unknown[0]!r} (the variants: "
                         f"{', '.join(map(str, labels))})")
    by_label = {v["label"]: v for v in doc["variants"]}
    return {**doc, "variants": [by_label[k] for k in keep]}


def _resolve_tuned(doc: dict, folder: Path) -> dict:
    """Each ``params: tuned`` controller's parameters from ``<folder>/tuned/<name>.yaml`` (the
    output of ``pipealign tune``), the entry's own ``config`` on top, and ``tuned_from`` set."""
    controllers = doc.get("controllers")
    if not isinstance(controllers, list):
        return doc
    out = []
    for i, c in enumerate(controllers):
        if isinstance(c, dict) and c.get("params") == "tuned":
            if c.get("tuned_from") is not None:
                raise ValueError(f"controllers.{i}.tuned_from: set by the loader from "
                                 "tuned/<name>.yaml, not by hand")
            stem = c.get("name")
            if isinstance(stem, str) and is_spec(stem):  # a plugin's file: its class's name
                try:
                    stem = controller_class(stem).name
                except ValueError as exc:
                    raise ValueError(f"controllers.{i}.name: {exc}") from None
            if c.get("tuned_set") is not None:  # checked before it is read from
                try:
                    path_name(c["tuned_set"])
                except ValueError as exc:
                    raise ValueError(f"controllers.{i}.tuned_set: {exc}") from None
            rel = f"tuned/{c['tuned_set'] + '/' if c.get('tuned_set') else ''}{stem}.yaml"
            path = folder / rel
            try:
                tuned = yaml.safe_load(path.read_text()) or {}
            except OSError:
                raise ValueError(f"controllers.{i}.params: tuned, but there is no {path} "
                                 f"(pipealign tune CONFIG --controller {c.get('name')})") from None
            if not isinstance(tuned, dict) or not isinstance(tuned.get("params"), dict) \
                    or tuned.get("controller") != c.get("name"):
                raise ValueError(f"controllers.{i}.params: {path} is not pipealign tune's output "
                                 f"for {c.get('name')!r} (controller, params)")
            if tuned.get("kind") == "recipe":
                raise ValueError(f"controllers.{i}.params: {path} is a tuned training recipe: train "
                                 "models from it (a training config's tuned:) and name their models_dir")
            c = {**c, "config": {**tuned["params"], **(c.get("config") or {})}, "tuned_from": rel}
        out.append(c)
    return {**doc, "controllers": out}
