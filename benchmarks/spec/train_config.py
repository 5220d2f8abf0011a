"""Training configs of the learned baselines (``pipealign train``): one pydantic schema, read like
the benchmark configs (``config.py``: includes, ``--set`` overrides, errors naming the field).

``algorithm`` picks PPO, SAC (stable-baselines3) or RecurrentPPO (sb3-contrib); its section
(``ppo``, shared by RecurrentPPO with ``recurrent``, or ``sac``) holds its hyperparameters, and
setting another algorithm's section is refused (it would have no effect). ``history`` stacks the
last ``k`` frames' features behind the current one (``controllers/ppo_features.py``). ``tuned``
names a ``pipealign tune`` output whose ``params`` override the recipe (``train.total_timesteps``
aside: the run's length is the config's). ``curve`` scores checkpoints on a benchmark config's
tuning split: the learning curve in the suite's units."""

from __future__ import annotations

from pathlib import Path
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_serializer, model_validator

from pipealign.benchmarks.spec.config import load_validated
from pipealign.controllers.residual import ResidualSpec
from pipealign.envs.config import EnvConfig
from pipealign.envs.world.conditions import TrainingRandomisation


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class PPOHyperparameters(_Strict):
    """stable-baselines3 PPO's arguments (``n_steps`` per environment)."""

    learning_rate: float = Field(3e-4, gt=0)
    lr_schedule: Literal["constant", "linear"] = "constant"  # linear: down to 0 at the end
    n_steps: int = Field(1024, ge=8)
    batch_size: int = Field(256, ge=8)
    n_epochs: int = Field(10, ge=1)
    gamma: float = Field(0.98, gt=0, le=1)
    gae_lambda: float = Field(0.95, gt=0, le=1)
    clip_range: float = Field(0.2, gt=0)
    ent_coef: float = Field(0.0, ge=0)
    vf_coef: float = Field(0.5, gt=0)
    max_grad_norm: float = Field(0.5, gt=0)
    net_arch: list[int] = [64, 64]
    log_std_init: float = -1.0


class SACHyperparameters(_Strict):
    """stable-baselines3 SAC's arguments (``train_freq`` in steps of each environment)."""

    learning_rate: float = Field(3e-4, gt=0)
    buffer_size: int = Field(300_000, ge=1000)
    learning_starts: int = Field(5_000, ge=0)
    batch_size: int = Field(256, ge=8)
    tau: float = Field(0.005, gt=0, le=1)
    gamma: float = Field(0.98, gt=0, le=1)
    train_freq: int = Field(1, ge=1)
    gradient_steps: int = Field(1, ge=1)
    ent_coef: str | float = Field("auto", description="'auto' (learned) or a fixed coefficient")
    net_arch: list[int] = [64, 64]
    log_std_init: float = -3.0
    squashing: Literal["signed-square", "tanh"] = Field(
        "signed-square", description="the command of the actor's tanh (controllers/sac_policy.py): "
        "signed-square, the committed models'; tanh, plain tanh reaching the speed limit")
    norm_reward: bool = Field(True, description="the reward divided by its discounted return's "
                              "running spread (SB3's VecNormalize), as every committed model's was")

    @model_serializer(mode="wrap")
    def _record(self, handler):
        doc = handler(self)
        if self.squashing == "signed-square":  # recorded as before the choice: studies keep their names
            doc.pop("squashing", None)
        if self.norm_reward:  # the same: recorded as before the key existed
            doc.pop("norm_reward", None)
        return doc


class RecurrentSpec(_Strict):
    """RecurrentPPO's LSTM (``ppo`` holds the rest of its hyperparameters)."""

    lstm_hidden_size: int = Field(64, ge=4)
    n_lstm_layers: int = Field(1, ge=1, le=3)


class CurveSpec(_Strict):
    """A learning curve in the suite's units: every ``every`` steps the policy so far runs a
    benchmark config's tuning split (its first ``scenarios`` scenarios) and its aggregate score
    (the tuner's objective) is written to ``learning_curve.csv``."""

    config: str = Field(description="a benchmark config with a tuning split, e.g. configs/tune_suite.yaml")
    every: int = Field(100_000, ge=1)
    scenarios: int | None = Field(None, ge=1, description="default: the whole split")
    keep: Literal["last", "best"] = Field(
        "last", description="the run's model: the last policy, or the curve's best point (ties: the later), "
        "a selection on the tuning split only, as rl-baselines3-zoo keeps EvalCallback's best model")


class LearnedTuningSpec(_Strict):
    """A study of a learned recipe (``pipealign tune CONFIG --controller ppo --recipe THIS``): each
    trial trains ``trial_steps`` with the search's hyperparameters and is scored as a classical
    controller's trial is, on the benchmark config's tuning split; the median pruner reads the
    score on the split's first ``report_scenarios`` scenarios every ``report_every`` steps."""

    budget_steps: int = Field(ge=1, description="training env steps of all trials (pruned ones "
                              "counted at what they ran); the study stops when they are spent")
    trial_steps: int = Field(ge=1)
    report_every: int = Field(100_000, ge=1)
    report_scenarios: int = Field(2, ge=1)
    sampler_seed: int = 0
    startup_trials: int = Field(5, ge=0)
    pruner_startup_trials: int = Field(3, ge=0)
    seeds_per_trial: int = Field(1, ge=1, le=5, description="training seeds a trial trains: its "
                                 "value is their mean (one seed's luck chose before; the pruner "
                                 "reads the first seed's curve)")
    histories: list[int] = Field([5, 8, 12], min_length=1, description="the feature histories "
                                 "the search may choose; 0 is the memoryless policy")

    @model_validator(mode="after")
    def _histories(self):
        if any(h < 0 or h > 32 for h in self.histories) or len(set(self.histories)) != len(self.histories):
            raise ValueError(f"histories: distinct frame counts of 0-32, got {self.histories}")
        return self


class SplitSpec(_Strict):
    """Training and held-out evaluation scenarios come from different master seeds, so no
    evaluation scenario can appear in training."""

    train_seed: int = Field(1, ge=0)
    eval_seed: int = Field(2, ge=0)
    eval_episodes: int = Field(8, ge=1)

    @model_validator(mode="after")
    def _disjoint(self):
        if self.train_seed == self.eval_seed:
            raise ValueError(f"split.eval_seed: must differ from split.train_seed ({self.train_seed})")
        return self


class TrainRunSpec(_Strict):
    total_timesteps: int = Field(300_000, ge=1)
    n_envs: int = Field(4, ge=1, le=512)
    vec_env: Literal["subproc", "dummy", "batched"] = Field(
        "subproc", description="subproc or dummy: SB3's vec envs of single envs (the shipped "
        "models'); batched: the native batched env (envs/vector_env.py), fast sensing only")
    eval_freq: int = Field(25_000, ge=1, description="environment steps between evaluations")
    checkpoint_freq: int = Field(50_000, ge=1, description="environment steps between checkpoints")
    seeds: list[int] = [0, 1, 2]
    torch_threads: int = Field(1, ge=1, le=64, description="torch's intra-op threads for the "
                               "updates (the rollout's small batches gain nothing from more)")
    resume_from: str | None = Field(None, description="each seed goes on from this model (a "
                                    "path with {seed}, e.g. results/models/X/seed{seed}/model.zip, "
                                    "its normalisation beside it) up to total_timesteps")

    @model_validator(mode="after")
    def _resume_names_the_seed(self):
        if self.resume_from is not None:
            try:
                one = self.resume_from.format(seed=0)
            except (KeyError, IndexError, ValueError):
                one = None
            if one is None or one == self.resume_from:
                raise ValueError(f"resume_from: {self.resume_from!r} must name each seed's model "
                                 "with {seed} and no other braces")
        return self

    @model_serializer(mode="wrap")
    def _record(self, handler):
        doc = handler(self)
        if self.resume_from is None:  # a run that starts anew dumps as before the key existed
            doc.pop("resume_from", None)
        return doc

    def resumed(self, seed: int) -> Path | None:
        """The model seed ``seed`` goes on from, None for a run that starts anew."""
        return None if self.resume_from is None else Path(self.resume_from.format(seed=seed))


class ImitationSpec(_Strict):
    """Imitation of a classical teacher before the RL (``benchmarks/jobs/imitation.py``): DAgger
    (Ross, Gordon & Bagnell 2011) on the recipe's own training envs, the teacher relabelling the
    states the learner visits. The first iteration's rollouts are the teacher's; every later
    one's are the learner's. Each iteration then fits the policy's mean action to the teacher's
    on every state gathered so far (squared error)."""

    teacher: str = Field(description="a registered classical controller (not learned, not an "
                         "oracle): what the policy imitates")
    params: dict = Field({}, description="its config (``tuned`` lays a pipealign tune output's "
                         "params here)")
    tuned: str | None = Field(None, description="the pipealign tune output the params came from")
    iterations: int = Field(8, ge=1, le=100, description="DAgger's iterations: the first rolls "
                            "out the teacher, the rest the learner")
    steps: int = Field(300, ge=1, description="steps of the batched env per iteration (each "
                       "n_envs env steps)")
    epochs: int = Field(6, ge=1, le=1000, description="passes over the gathered states per iteration")
    batch_size: int = Field(2048, ge=8)
    learning_rate: float = Field(1e-3, gt=0)

    @field_validator("teacher")
    @classmethod
    def _classical(cls, name: str) -> str:
        from pydantic import ValidationError

        try:  # the residual's law's test: registered, classical, reading observations only
            return ResidualSpec(controller=name).controller
        except ValidationError as exc:
            msg = exc.errors()[0]["msg"].removeprefix("Value error, ")
            if "not a registered controller" in msg:
                raise ValueError(msg) from None
            raise ValueError(f"{name!r}: a teacher is a classical controller that reads "
                             "observations only (not learned, not an oracle)") from None

    def as_law(self) -> ResidualSpec:
        """The teacher as the batched env runs a law per row (``sb3_vec.BatchedPolicyVecEnv``)."""
        return ResidualSpec(controller=self.teacher, params=self.params, bound=1.0, tuned=self.tuned)


class TrainConfig(_Strict):
    """A training run of a learned baseline (``pipealign train``)."""

    name: str
    algorithm: Literal["ppo", "sac", "recurrent_ppo"] = "ppo"
    history: int = Field(0, ge=0, le=32, description="earlier frames stacked behind the current one")
    period_feature: bool = Field(False, description="the control period as one more input "
                                 "(controllers/ppo_features.py): a policy for several camera rates")
    env: EnvConfig = EnvConfig(sensing="fast")
    randomisation: TrainingRandomisation = TrainingRandomisation()
    split: SplitSpec = SplitSpec()
    ppo: PPOHyperparameters | None = PPOHyperparameters()
    sac: SACHyperparameters | None = None
    recurrent: RecurrentSpec | None = None
    train: TrainRunSpec = TrainRunSpec()
    curve: CurveSpec | None = None
    tuning: LearnedTuningSpec | None = None
    tuned: str | None = Field(None, description="a pipealign tune output whose params it trains with")
    residual: ResidualSpec | None = Field(None, description="a residual policy: the classical law "
                                          "whose command the action corrects (controllers/residual.py)")
    imitation: ImitationSpec | None = Field(None, description="imitation of a classical teacher "
                                            "before the RL (DAgger): a policy warm-started by it")

    @model_validator(mode="after")
    def _one_algorithm(self):
        # A section another algorithm reads would have no effect: refused (an included recipe's
        # is dropped with `ppo: null`).
        used = {"ppo": {"ppo"}, "sac": {"sac"}, "recurrent_ppo": {"ppo", "recurrent"}}[self.algorithm]
        for name in sorted({"ppo", "sac", "recurrent"} - used):
            if getattr(self, name) is not None and name in self.model_fields_set:
                raise ValueError(f"{name}: acts only with another algorithm, and algorithm is "
                                 f"{self.algorithm!r} (drop an included one with {name}: null)")
        if self.residual is not None and self.algorithm != "ppo":
            raise ValueError(f"residual: a correction trained by PPO (controller ppo_residual); "
                             f"algorithm is {self.algorithm!r}")
        if self.train.resume_from is not None and self.algorithm == "sac":
            raise ValueError("train.resume_from: SAC's replay buffer is not checkpointed, so a SAC "
                             "seed cannot go on from a model; train it anew")
        if self.train.resume_from is not None and self.curve is not None and self.curve.keep == "best":
            raise ValueError("train.resume_from: curve.keep: best chooses among the whole run's "
                             "points, which a resumed run did not score")
        if self.imitation is not None and (self.algorithm != "ppo" or self.residual is not None):
            raise ValueError("imitation: a pure PPO policy's warm start (algorithm ppo, no residual); "
                             f"algorithm is {self.algorithm!r}"
                             + (" with a residual" if self.residual is not None else ""))
        if self.imitation is not None and self.ppo_.lr_schedule != "constant":
            raise ValueError("imitation: the RL after it counts its steps from the imitation's, so "
                             "a decaying ppo.lr_schedule would start part-way down; use constant")
        if self.imitation is not None and self.train.vec_env != "batched":
            raise ValueError("imitation: the teacher runs in the batched training env; set "
                             f"train.vec_env: batched (got {self.train.vec_env!r})")
        if self.imitation is not None and self.train.resume_from is not None:
            raise ValueError("imitation: a run that goes on from a model (train.resume_from) "
                             "imitates nothing; drop one of the two")
        if self.randomisation.families and self.train.vec_env != "batched":
            raise ValueError("randomisation.families: each family's env is built by the batched "
                             f"training env; set train.vec_env: batched (got {self.train.vec_env!r})")
        return self

    @model_serializer(mode="wrap")
    def _record_as_before(self, handler):
        doc = handler(self)
        if self.imitation is None:  # a recipe without it dumps as before the key existed
            doc.pop("imitation", None)
        return doc

    @property
    def controller(self) -> str:
        """The controller that runs this recipe's models (``ppo_residual`` for a residual one)."""
        return "ppo_residual" if self.residual is not None else self.algorithm

    @property
    def ppo_(self) -> PPOHyperparameters:
        return self.ppo or PPOHyperparameters()

    @property
    def sac_(self) -> SACHyperparameters:
        return self.sac or SACHyperparameters()

    @property
    def recurrent_(self) -> RecurrentSpec:
        return self.recurrent or RecurrentSpec()


def load_train_config(path: str | Path, overrides: list[str] = ()) -> TrainConfig:
    """Read, compose, override and validate a training config (ValueError naming the field);
    a ``tuned`` file's ``params`` (a ``pipealign tune`` output) laid over the recipe."""
    cfg = load_validated(TrainConfig, path, overrides)
    cfg = with_tuned(cfg, Path(path)) if cfg.tuned else cfg
    cfg = with_residual_law(cfg, Path(path)) if cfg.residual and cfg.residual.tuned else cfg
    return with_teacher_params(cfg, Path(path)) if cfg.imitation and cfg.imitation.tuned else cfg


def _tuned_file(name: str, path: Path) -> Path:
    tuned = Path(name)  # as given, else from the repository (configs name files so)
    return tuned if tuned.is_file() else path.resolve().parent.parent / name


def with_residual_law(cfg: TrainConfig, path: Path) -> TrainConfig:
    """``residual.tuned``'s params (a classical ``pipealign tune`` output of ``residual.controller``)
    under the recipe's own ``residual.params``."""
    r = cfg.residual
    params = _tuned_law_params("residual", r.controller, r.tuned, r.params, path)
    return cfg.model_copy(update={"residual": r.model_copy(update={"params": params})})


def with_teacher_params(cfg: TrainConfig, path: Path) -> TrainConfig:
    """``imitation.tuned``'s params (a ``pipealign tune`` output of ``imitation.teacher``) under
    the recipe's own ``imitation.params``."""
    m = cfg.imitation
    params = _tuned_law_params("imitation", m.teacher, m.tuned, m.params, path, "teacher")
    return cfg.model_copy(update={"imitation": m.model_copy(update={"params": params})})


def _tuned_law_params(section: str, controller: str, tuned: str, own: dict, path: Path,
                      role: str = "controller") -> dict:
    """A classical ``pipealign tune`` output's params for ``controller``, the recipe's ``own`` on
    top, validated; ValueError naming ``section``.tuned."""
    import yaml

    try:
        doc = yaml.safe_load(_tuned_file(tuned, path).read_text())
    except OSError:
        raise ValueError(f"{section}.tuned: {tuned} not found") from None
    if not isinstance(doc, dict) or not isinstance(doc.get("params"), dict):
        raise ValueError(f"{section}.tuned: {tuned} is not a pipealign tune output (no params)")
    if doc.get("controller") != controller:
        raise ValueError(f"{section}.tuned: {tuned} tuned {doc.get('controller')!r}, and "
                         f"{section}.{role} is {controller!r}")
    params = {**doc["params"], **own}
    try:
        from pipealign.controllers import controller_config

        controller_config(controller, params)
    except ValueError as exc:
        raise ValueError(f"{section}.tuned: {tuned}'s params: {exc}") from None
    return params


def with_tuned(cfg: TrainConfig, path: Path) -> TrainConfig:
    import yaml

    tuned = _tuned_file(cfg.tuned, path)
    try:
        doc = yaml.safe_load(tuned.read_text())
    except OSError:
        raise ValueError(f"tuned: {cfg.tuned} not found") from None
    if not isinstance(doc, dict) or doc.get("kind") != "recipe" or not isinstance(doc.get("params"), dict):
        raise ValueError(f"tuned: {cfg.tuned} is not a learned recipe's pipealign tune output")
    if doc.get("algorithm") != cfg.algorithm:
        raise ValueError(f"tuned: {cfg.tuned} tuned {doc.get('algorithm')!r}, and algorithm is "
                         f"{cfg.algorithm!r}")
    merged = cfg.model_dump(mode="json", exclude_unset=True)
    for key, value in doc["params"].items():
        merged[key] = {**merged.get(key, {}), **value} if isinstance(value, dict) else value
    try:
        return TrainConfig.model_validate(merged)
    except ValueError as exc:
        raise ValueError(f"tuned: {cfg.tuned}'s params: {exc}") from None
