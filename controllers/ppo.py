"""Learned policies (stable-baselines3 PPO and SAC, sb3-contrib's RecurrentPPO) as controllers.

A policy sees the features of :mod:`.ppo_features`: the measured centre coarsely (``e / 100
mm``) and finely (``tanh(e / 2 mm)``, so that the last millimetre is as visible to the network as
the first hundred), the previous command as a fraction of the speed limit, the frame's validity
and the measurement's age, and, when it was trained with a history, the same for the last ``k``
frames (``k`` is read from the model's input size). Its action ``a`` in ``[-1, 1]^2`` maps to
``u = a |a| u_max`` (:func:`command_of_action`): full speed at the ends, and a fine lever near
zero (``a = 0.1`` is 1 mm/s), where holding the last tenth of a millimetre needs it and where
exploration noise would otherwise shake the pipe. :class:`PolicyInterface` applies the same
mapping to the environment during training, so the trained policy and its controller agree by
construction. At evaluation the action is the policy's deterministic one (its mean; SAC's
squashed mean); a recurrent policy carries its LSTM state from step to step, cleared by
``reset()``.

PPO's and SAC's networks (``ppo_policy``, ``sac_policy``) are odd in the offset and command
features, as the rig is symmetric, so the policy rests exactly on the axis. A model directory
holds ``model.zip`` and the normalisation statistics (of the reward only for the symmetric
networks, and of the observation too for a plain one, applied here, frozen): ``vecnormalize.npz``,
plain arrays read without unpickling (:func:`read_normalisation`), or, in a folder trained
before it, SB3's ``vecnormalize.pkl``, a pickle (loading it runs whatever code it holds: read
with a warning, once a process; :func:`convert_normalisation` writes the ``.npz`` beside it).
``model.zip`` itself holds pickled objects too: SB3 loads it as trusted input
(``docs/security.md``). ``training_seed`` picks ``<models_dir>/seed<N>``.
"""

from __future__ import annotations

import io
import pickle
import warnings
from contextlib import contextmanager
from contextvars import ContextVar
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import ClassVar

import numpy as np
from pydantic import Field, model_validator

from pipealign.envs.files import atomic_write

from .base import Controller, ControllerConfig, register
from .ppo_features import FeatureHistory, PolicyInterface, command_of_action, history_of, policy_features

__all__ = ["LearnedConfig", "LearnedController", "PPOController", "PolicyInterface",
           "Normalisation", "PickleNormalisationWarning", "RecurrentPPOController",
           "SACController", "check_model_dir", "command_of_action", "convert_normalisation",
           "load_policy", "policy_features", "read_normalisation", "save_normalisation"]

_REPO = Path(__file__).resolve().parents[1]
TRAIN_HINT = {"ppo": "configs/ppo.yaml", "sac": "configs/sac_suite.yaml",
              "recurrent_ppo": "configs/recurrent_ppo_suite.yaml"}


def resolve_model_dir(path: str) -> Path:
    """A model directory as given, else relative to the repository (configs name it so)."""
    p = Path(path)
    return p if p.is_absolute() or p.exists() else _REPO / p


def missing_models(path: str) -> str | None:
    """One line naming a models folder that is neither where ``path`` points nor in the
    repository, and how to get it (an installed package carries no models); None when it is."""
    if resolve_model_dir(path).is_dir():
        return None
    name = Path(path).name
    recipe = name if (_REPO / "configs" / f"{name}.yaml").is_file() else "<its training config>"
    return (f"models_dir {path}: no such folder, here or in {_REPO} (the installed package carries "
            f"no models): run from a checkout of the repository, which has them, or train them with "
            f"`pipealign train {recipe}` and point models_dir at the run")


# Off while a committed suite's config is read to rank an entry beside it: its learned entries
# are never rerun, so their models need not be here (benchmarks/jobs/evaluate.py).
_models_needed: ContextVar[bool] = ContextVar("models_needed", default=True)


def models_needed() -> bool:
    """False within :func:`models_not_needed`: a config read, not run, needs no models folder."""
    return _models_needed.get()


@contextmanager
def models_not_needed():
    """Within it, a learned config validates without its models folder (the entry is read, not
    run); the models are still checked where one is loaded."""
    token = _models_needed.set(False)
    try:
        yield
    finally:
        _models_needed.reset(token)


NORMALISATION = "vecnormalize.npz"  # plain arrays, read with allow_pickle=False
PICKLED_NORMALISATION = "vecnormalize.pkl"  # SB3's own format, in folders trained before the npz
_FLAGS = ("norm_obs", "norm_reward", "training")
_NUMBERS = ("clip_obs", "clip_reward", "gamma", "epsilon")
_pickle_warned = False  # the pickle warning is given once a process, not once an episode


class PickleNormalisationWarning(UserWarning):
    """A model folder's normalisation was read from a pickle, which can run code."""


@dataclass(frozen=True)
class Normalisation:
    """What SB3's ``VecNormalize`` keeps of a training, as plain numbers: its switches and
    constants, and the running mean, variance and count of the observation (``obs_*``, None
    when ``norm_obs`` is off and none was kept) and of the discounted return (``ret_*``)."""

    norm_obs: bool
    norm_reward: bool
    training: bool
    clip_obs: float
    clip_reward: float
    gamma: float
    epsilon: float
    ret_mean: np.ndarray
    ret_var: np.ndarray
    ret_count: float
    obs_mean: np.ndarray | None = None
    obs_var: np.ndarray | None = None
    obs_count: float | None = None

    @classmethod
    def of(cls, vec_normalize) -> Normalisation:
        """A ``VecNormalize``'s statistics (also one unpickled without its env)."""
        d = vars(vec_normalize)  # attribute access on a VecNormalize without a venv recurses
        obs = d.get("obs_rms")
        if isinstance(obs, dict):
            raise ValueError("normalisation of dict observations (norm_obs_keys) is not supported")
        ret = d["ret_rms"]
        kw = {k: bool(d[k]) for k in _FLAGS} | {k: float(d[k]) for k in _NUMBERS}
        if obs is not None:
            kw |= {"obs_mean": np.asarray(obs.mean, np.float64), "obs_var": np.asarray(obs.var, np.float64),
                   "obs_count": float(obs.count)}
        return cls(**kw, ret_mean=np.asarray(ret.mean, np.float64),
                   ret_var=np.asarray(ret.var, np.float64), ret_count=float(ret.count))

    def arrays(self) -> dict[str, np.ndarray]:
        """The ``vecnormalize.npz`` fields (the observation's only when kept)."""
        out = {k: np.asarray(getattr(self, k)) for k in (*_FLAGS, *_NUMBERS)}
        out |= {k: np.asarray(getattr(self, k), np.float64) for k in ("ret_mean", "ret_var", "ret_count")}
        if self.obs_mean is not None:
            out |= {k: np.asarray(getattr(self, k), np.float64) for k in ("obs_mean", "obs_var", "obs_count")}
        return out

    @classmethod
    def from_arrays(cls, z) -> Normalisation:
        """From ``vecnormalize.npz``'s fields; ValueError naming a missing or wrong one."""
        def scalar(k, kind):
            if k not in z:
                raise ValueError(f"no field {k!r}")
            a = np.asarray(z[k])
            if a.shape != () or a.dtype.kind not in kind:
                raise ValueError(f"field {k!r} is not a {'flag' if kind == 'b' else 'number'}")
            return a.item()

        def vector(k, shape=None):
            if k not in z:
                raise ValueError(f"no field {k!r}")
            a = np.asarray(z[k])
            if a.dtype.kind != "f" or (shape is not None and a.shape != shape) or not np.all(np.isfinite(a)):
                raise ValueError(f"field {k!r} is not finite floats of shape {shape or a.shape}")
            return a.astype(np.float64)

        kw = {k: bool(scalar(k, "b")) for k in _FLAGS} | {k: float(scalar(k, "fiu")) for k in _NUMBERS}
        kw |= {"ret_mean": vector("ret_mean", ()), "ret_var": vector("ret_var", ()),
               "ret_count": float(vector("ret_count", ()))}
        if "obs_mean" in z or kw["norm_obs"]:
            mean = vector("obs_mean")
            if mean.ndim != 1:
                raise ValueError("field 'obs_mean' is not a vector")
            kw |= {"obs_mean": mean, "obs_var": vector("obs_var", mean.shape),
                   "obs_count": float(vector("obs_count", ()))}
            if np.any(kw["obs_var"] < 0):
                raise ValueError("field 'obs_var' has a negative variance")
        if not (kw["clip_obs"] > 0 and kw["epsilon"] >= 0):
            raise ValueError("clip_obs must be > 0 and epsilon >= 0")
        return cls(**kw)

    def normaliser(self):
        """The frozen observation normalisation SB3 applies (None when ``norm_obs`` is off)."""
        if not self.norm_obs:
            return None
        mean, scale = self.obs_mean, np.sqrt(self.obs_var + self.epsilon)
        return lambda x: np.clip((x - mean) / scale, -self.clip_obs, self.clip_obs)


def save_normalisation(vec_normalize, path: Path) -> None:
    """A ``VecNormalize``'s statistics (or a :class:`Normalisation`) to ``path`` as a plain
    ``.npz``, atomically."""
    norm = vec_normalize if isinstance(vec_normalize, Normalisation) else Normalisation.of(vec_normalize)
    buf = io.BytesIO()
    np.savez(buf, **norm.arrays())
    atomic_write(path, buf.getvalue())


def normalisation_path(model_dir: Path) -> Path | None:
    """The folder's normalisation file: the ``.npz`` if there is one, else the ``.pkl``, else None."""
    for name in (NORMALISATION, PICKLED_NORMALISATION):
        if (Path(model_dir) / name).is_file():
            return Path(model_dir) / name
    return None


def read_normalisation(path: Path) -> Normalisation:
    """A normalisation file: a ``.npz`` is read as plain arrays (``allow_pickle=False``: an object
    array in it is refused, never unpickled); a ``.pkl`` is unpickled, with a
    :class:`PickleNormalisationWarning` the first time in a process. ValueError if unreadable."""
    global _pickle_warned
    path = Path(path)
    if path.suffix != ".pkl":
        try:
            with np.load(path, allow_pickle=False) as z:
                return Normalisation.from_arrays(z)
        except (ValueError, OSError, KeyError, EOFError) as exc:
            raise ValueError(f"{path}: not a normalisation file ({exc})") from None
    if not _pickle_warned and not _shipped(path):
        _pickle_warned = True
        warnings.warn(f"{path} is a pickle, and loading a pickle runs whatever code it holds: read it "
                      f"only if you trust where it came from. Convert it to plain arrays with "
                      f"`python -c \"from pipealign.controllers.ppo import convert_normalisation as c; "
                      f"c('{path.parent}')\"` (writes {NORMALISATION} beside it, read instead from "
                      f"then on; then delete the .pkl). Other model "
                      f"folders' pickles are read without a further warning in this process.",
                      PickleNormalisationWarning, stacklevel=2)
    with open(path, "rb") as f:
        return Normalisation.of(pickle.load(f))  # noqa: S301 - the legacy format, warned above


def _shipped(path: Path) -> bool:
    """A model this checkout ships (``results/models/``, committed beside the code, as trusted as
    the code itself): its pickle is read without the warning."""
    try:
        path.resolve().relative_to((_REPO / "results" / "models").resolve())
    except ValueError:
        return False
    return True


def convert_normalisation(model_dir: Path) -> Path:
    """Write ``vecnormalize.npz`` with the very numbers of a folder's ``vecnormalize.pkl`` (which
    is kept: delete it once converted); the written path."""
    source = Path(model_dir) / PICKLED_NORMALISATION
    if not source.is_file():
        raise ValueError(f"{source} not found: nothing to convert")
    with warnings.catch_warnings():  # converting is choosing to trust it
        warnings.simplefilter("ignore", PickleNormalisationWarning)
        norm = read_normalisation(source)
    save_normalisation(norm, Path(model_dir) / NORMALISATION)
    return Path(model_dir) / NORMALISATION


def check_model_dir(path: Path, algorithm: str = "ppo") -> None:
    """ValueError naming what is missing in a model directory."""
    hint = (f"(train one with `pipealign train {TRAIN_HINT[algorithm]}`, or point models_dir at a "
            f"trained run)")
    if not (path / "model.zip").is_file():
        raise ValueError(f"model: {path / 'model.zip'} not found {hint}")
    if normalisation_path(path) is None:
        raise ValueError(f"model: {path / NORMALISATION} (or the older {PICKLED_NORMALISATION}) "
                         f"not found {hint}")


def algorithm_class(name: str):
    """The SB3 (or sb3-contrib) class of a learned algorithm's name."""
    if name == "recurrent_ppo":
        from sb3_contrib import RecurrentPPO

        return RecurrentPPO
    import stable_baselines3

    from . import ppo_policy, sac_policy  # noqa: F401 - the network classes the models name

    return {"ppo": stable_baselines3.PPO, "sac": stable_baselines3.SAC}[name]


class ActingOnlyOptimizer:
    """The optimizer of a model loaded to act, in the place of the Adam it trained with: SB3
    builds a policy's optimizer on load, and torch's first optimizer imports ``torch._dynamo``
    (1.5-1.8 s of each benchmark worker). Acting never steps it; its saved state is dropped."""

    def __init__(self, params, **kwargs):
        pass

    def load_state_dict(self, state_dict, strict: bool = True) -> None:
        pass


def acting_only(path: Path) -> dict:
    """SB3 ``custom_objects`` that load the model at ``path`` with :class:`ActingOnlyOptimizer`
    (the rest of its saved ``policy_kwargs`` kept: the network is the one it trained)."""
    import zipfile

    from stable_baselines3.common.save_util import json_to_data

    with zipfile.ZipFile(path) as archive:
        kwargs = json_to_data(archive.read("data").decode()).get("policy_kwargs") or {}
    return {"policy_kwargs": {**kwargs, "optimizer_class": ActingOnlyOptimizer}}


@lru_cache(maxsize=16)
def load_policy(model_dir: Path, algorithm: str = "ppo"):
    """(SB3 model, observation normaliser or None) of a model directory (cached: a benchmark
    builds a controller per episode, and loading costs more than an episode's inference)."""
    check_model_dir(model_dir, algorithm)
    try:
        model = algorithm_class(algorithm).load(model_dir / "model.zip", device="cpu",
                                                custom_objects=acting_only(model_dir / "model.zip"))
        norm = read_normalisation(normalisation_path(model_dir))
    except Exception as exc:  # a truncated or foreign file: say which
        raise ValueError(f"model: cannot load {model_dir} as {algorithm}: {exc}") from exc
    shape = model.observation_space.shape
    if len(shape) != 1 or model.action_space.shape != (2,):
        raise ValueError(f"model: {model_dir} was trained for observations {shape} and actions "
                         f"{model.action_space.shape}, not (8 (k + 1),) and (2,)")
    try:
        history_of(shape[0])
    except ValueError as exc:
        raise ValueError(f"model: {model_dir}: {exc}") from None
    if norm.norm_obs and norm.obs_mean.shape != shape:
        raise ValueError(f"model: {model_dir}: the normalisation is of observations "
                         f"{norm.obs_mean.shape}, the model's are {shape}")
    return model, norm.normaliser()


class LearnedConfig(ControllerConfig):
    algorithm: ClassVar[str] = "ppo"  # which SB3 class loads the model
    models_dir: str = Field("results/models/ppo", description="holds seed<N>/model.zip")
    training_seed: int = Field(0, ge=0)

    @model_validator(mode="after")
    def _model_exists(self):
        if not _models_needed.get():
            return self
        missing = missing_models(self.models_dir)
        if missing is not None:
            raise ValueError(missing)
        check_model_dir(self.model_dir, self.algorithm)
        return self

    @property
    def model_dir(self) -> Path:
        return resolve_model_dir(self.models_dir) / f"seed{self.training_seed}"


class LearnedController(Controller):
    """A trained policy of ``Config.algorithm``; subclasses name the algorithm."""

    Config = LearnedConfig

    @classmethod
    def models_dir_of(cls, config: dict | None) -> str:
        """The model folder an entry's ``config`` names (without validating it), else the default."""
        return (config or {}).get("models_dir") or cls.Config.model_fields["models_dir"].default

    @classmethod
    def seed_folders(cls, config: dict | None, training_seeds: list[int]) -> dict[int, Path]:
        """Each training seed's model folder of an entry (``training_seeds``, else its config's)."""
        root = resolve_model_dir(cls.models_dir_of(config))
        seeds = training_seeds or [(config or {}).get("training_seed", 0)]
        return {s: root / f"seed{s}" for s in seeds}

    @classmethod
    def episode_inputs(cls, config: LearnedConfig) -> list[Path]:
        """The model and its normalisation statistics (whatever their format)."""
        return sorted(p for p in config.model_dir.iterdir()
                      if p.name == "model.zip" or p.name.startswith("vecnormalize."))

    def _reset(self) -> None:
        if not hasattr(self, "model"):
            import torch

            torch.set_num_threads(1)  # a small MLP: threads cost more than they give
            self.model, self.normalise = load_policy(self.config.model_dir, self.Config.algorithm)
            # the input size says the history, and whether the control period is an input
            self.memory = FeatureHistory.for_inputs(self.model.observation_space.shape[0], self.rig.dt_s)
        self.memory.reset()

    def features(self, observation: dict) -> np.ndarray:
        x = self.memory.push(policy_features(observation, self.rig.speed_limit))
        return x if self.normalise is None else self.normalise(x)

    def _act(self, observation: dict) -> np.ndarray:
        import torch

        x = torch.from_numpy(self.features(observation).astype(np.float32))
        with torch.no_grad():
            action = self.action(x)
        return command_of_action(action[0].numpy(), self.rig.speed_limit)

    def action(self, x):
        from .ppo_policy import deterministic_action

        return deterministic_action(self.model.policy, x)


class PPOConfig(LearnedConfig):
    pass


@register
class PPOController(LearnedController):
    name = "ppo"
    Config = PPOConfig


class SACConfig(LearnedConfig):
    models_dir: str = Field("results/models/sac_suite", description="holds seed<N>/model.zip")
    algorithm: ClassVar[str] = "sac"


@register
class SACController(LearnedController):
    """SAC's policy; its action mapped to the command by the squashing the model was trained
    with (``sac_policy``: ``signed-square`` for a model older than the choice)."""

    name = "sac"
    Config = SACConfig

    def action(self, x):
        import torch

        from .sac_policy import interface_action

        y = self.model.policy.actor(x, deterministic=True)  # tanh of the mean
        squashing = getattr(self.model.policy, "squashing", "signed-square")
        if squashing == "signed-square":
            return y  # the committed models' command, to the bit
        return torch.from_numpy(interface_action(y.numpy(), squashing))


class RecurrentPPOConfig(LearnedConfig):
    models_dir: str = Field("results/models/recurrent_ppo_suite",
                            description="holds seed<N>/model.zip")
    algorithm: ClassVar[str] = "recurrent_ppo"


@register
class RecurrentPPOController(LearnedController):
    """sb3-contrib's RecurrentPPO: an LSTM policy, its state carried across steps."""

    name = "recurrent_ppo"
    Config = RecurrentPPOConfig

    def _reset(self) -> None:
        super()._reset()
        self.state, self.start = None, np.ones((1,), bool)

    def _act(self, observation: dict) -> np.ndarray:
        action, self.state = self.model.predict(self.features(observation), state=self.state,
                                                episode_start=self.start, deterministic=True)
        self.start = np.zeros((1,), bool)
        return command_of_action(np.asarray(action)[0], self.rig.speed_limit)
