"""The training env of a recipe with ``randomisation.families``: each suite task's family in
the env of its own config, side by side as one SB3 vec env.

A family (:class:`~pipealign.envs.world.conditions.TrainingFamily`) is a suite task as the
tuning split poses it: its env overrides (a heavier lunette, another camera rate) laid over the
recipe's env as a variant's are over the suite's, its conditions, its band (the reward's). The
families of one env config share a group; a group's sub-envs draw among its families with
equal chances (``training_scenario``), and each group has a share of the ``train.n_envs``
sub-envs in proportion to its families, so every family gets about the same share of the
training steps. Every episode keeps the recipe's length in seconds (``horizon_steps`` follows
the family's control period unless the family sets it). Every group steps on the batched env
(``envs/vector_env.py``), whose sub-envs each step their scenario's own true lunette (a plant
deviation), so the families that draw one share a group with the nominal plant. Sub-env ``i``
of the whole (groups in order) plays scenarios ``i, i + n_envs, ...`` of the training stream,
so no two sub-envs share a scenario, whatever their group.
"""

from __future__ import annotations

import json
from dataclasses import dataclass

from pydantic import ValidationError

from pipealign.benchmarks.spec.loading import first_error
from pipealign.benchmarks.spec.train_config import TrainConfig
from pipealign.envs.config import EnvConfig
from pipealign.envs.world.conditions import TrainingFamily, training_scenario


def family_env(cfg: TrainConfig, family: TrainingFamily) -> EnvConfig:
    """The env of ``family``'s episodes: the recipe's env with the family's overrides on top
    (a shallow merge, as a suite's variant), the family's band as the reward's (``band_mm`` of
    a ``settle`` reward, ``bonus_band_mm`` of the measured one), and the recipe's episode length
    in seconds at the family's control period unless the family sets ``horizon_steps``."""
    _, dt, steps, _ = cfg.env.plant()
    doc = {**cfg.env.model_dump(mode="json"), **family.env}
    if family.band_mm is not None:
        reward = dict(doc.get("reward") or {})
        reward["band_mm" if reward.get("kind") == "settle" else "bonus_band_mm"] = family.band_mm
        doc["reward"] = reward
    try:
        env = EnvConfig.model_validate(doc)
        if "horizon_steps" not in family.env:
            own_dt = env.plant()[1]
            env = EnvConfig.model_validate({**doc, "horizon_steps": max(1, round(steps * dt / own_dt))})
    except ValidationError as exc:
        raise ValueError(first_error(f"randomisation.families.{family.label}.env", exc)) from None
    return env


@dataclass(frozen=True)
class FamilyGroup:
    """Families of one env config: ``n_envs`` sub-envs from ``first`` (an index of the whole)."""

    env: EnvConfig
    families: tuple[TrainingFamily, ...]
    first: int
    n_envs: int


def family_groups(cfg: TrainConfig) -> list[FamilyGroup]:
    """The recipe's families grouped by env config (in the families' order), with their shares
    of ``train.n_envs`` (largest remainders, at least one each)."""
    families = cfg.randomisation.families
    keyed: dict[str, list] = {}
    for f in families:
        env = family_env(cfg, f)
        key = json.dumps(env.model_dump(mode="json"), sort_keys=True)
        keyed.setdefault(key, [env, []])[1].append(f)
    n = cfg.train.n_envs
    if n < len(keyed):
        raise ValueError(f"train.n_envs: the families need {len(keyed)} envs of their own config "
                         f"at least, got {n} (give at least one sub-env to each)")
    quotas = [n * len(fs) / len(families) for _, fs in keyed.values()]
    sizes = [max(1, int(q)) for q in quotas]
    for k in sorted(range(len(sizes)), key=lambda k: sizes[k] - quotas[k]):  # largest remainders
        if sum(sizes) >= n:
            break
        sizes[k] += 1
    while sum(sizes) > n:  # the minimum of one each took more than the floors left
        sizes[sizes.index(max(sizes))] -= 1
    groups, first = [], 0
    for (env, fs), size in zip(keyed.values(), sizes, strict=True):
        groups.append(FamilyGroup(env, tuple(fs), first, size))
        first += size
    return groups


def family_training_env(cfg: TrainConfig):
    """One SB3 vec env of every family group (:func:`family_groups`), in order, each a batched
    env (no monitor: the caller's ``VecMonitor`` goes on top)."""
    from pipealign.benchmarks.jobs.sb3_vec import BatchedPolicyVecEnv, ConcatVecEnv
    from pipealign.envs.vector_env import PipeAlignVectorEnv

    n, seed = cfg.train.n_envs, cfg.split.train_seed
    parts = []
    for g in family_groups(cfg):
        spec = cfg.randomisation.model_copy(update={"families": list(g.families)})
        venv = PipeAlignVectorEnv(g.n_envs, config=g.env, autoreset_mode="same-step")
        venv.scenario_stream = _stream(spec, seed, g.first, n, venv.horizon * venv.dt)
        parts.append(BatchedPolicyVecEnv(venv, cfg.history, cfg.period_feature, cfg.residual))
    return ConcatVecEnv(parts)


def _stream(spec, seed: int, first: int, stride: int, horizon_s: float):
    return lambda i, k: training_scenario(spec, seed, first + i + stride * k, horizon_s)
