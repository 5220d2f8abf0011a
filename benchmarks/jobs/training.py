"""Training the learned baselines on ``PipeAlign-v0`` (``pipealign train``): stable-baselines3
PPO or SAC, or sb3-contrib's RecurrentPPO (``algorithm``), on the same features and conditions.

Each training environment draws its episodes from the domain randomisation
(:class:`~pipealign.envs.world.scenario.Randomisation`): scenario ``k`` of environment ``i`` is
``training_scenario(spec, split.train_seed, i + n_envs * k)``, a pure function of those
numbers, so a run is reproducible and no two environments share an episode. The held-out
evaluation scenarios come from ``split.eval_seed`` (a different master seed: the split is
disjoint by construction, and the config refuses equal seeds). The policy meets the env through
:class:`~pipealign.controllers.ppo_features.PolicyInterface`, the same mapping (and the same
``history`` of frames) the controller uses. Each env is wrapped in one ``Monitor`` (single envs)
or the vector in one ``VecMonitor`` (the batched env, and the evaluation env always), never both.

A run directory holds ``model.zip`` and ``vecnormalize.npz`` (what the controller loads; the
normalisation as plain arrays, never a pickle: ``docs/security.md``),
``config.json`` (the resolved config), ``run.json`` (seed, split, provenance, wall time,
environment steps, steps per second), ``progress.csv`` and the TensorBoard event file
(``tensorboard --logdir`` on the folder), ``checkpoints/`` (model and normalisation every
``checkpoint_freq`` steps, the normalisation as ``<algorithm>_vecnormalize_<N>_steps.npz``),
``eval/evaluations.npz`` and ``training_curve.png``; with ``curve``, ``learning_curve.csv``
(environment steps, wall time, the tuning split's aggregate score) and ``learning_curve.png``;
with ``curve.keep: best``, ``model.zip`` is the curve's best point (recorded in ``run.json``'s
``kept``) and the last policy is ``model_last.zip`` beside it (``vecnormalize_last.npz``).
"""

from __future__ import annotations

import shutil
import time
from pathlib import Path

import gymnasium as gym
import numpy as np

from pipealign.benchmarks.spec.train_config import TrainConfig, load_train_config
from pipealign.controllers.ppo_features import PolicyInterface
from pipealign.envs.world.conditions import training_scenario
from pipealign.envs.world.scenario import Randomisation, Scenario


class ScenarioStream(gym.Wrapper):
    """Resets the env into scenarios ``first, first + stride, ...`` of a randomised stream; with
    ``cycle`` it goes round ``cycle`` scenarios (a fixed evaluation set)."""

    def __init__(self, env: gym.Env, spec: Randomisation, master_seed: int, first: int,
                 stride: int, cycle: int | None = None):
        super().__init__(env)
        self.randomisation, self.master_seed = spec, master_seed
        self.first, self.stride, self.cycle = first, stride, cycle
        self.episodes = 0

    def scenario(self, k: int) -> Scenario:
        k = k % self.cycle if self.cycle else k
        horizon_s = self.env.unwrapped.horizon * self.env.unwrapped.dt
        index = self.first + self.stride * k
        return training_scenario(self.randomisation, self.master_seed, index, horizon_s)

    def reset(self, *, seed=None, options=None):
        sc = self.scenario(self.episodes)
        self.episodes += 1
        return self.env.reset(seed=seed, options={**(options or {}), "scenario": sc})


def _env_factory(cfg: TrainConfig, master_seed: int, first: int, stride: int,
                 cycle: int | None = None, monitor: bool = True, env_config=None, spec=None):
    """A single env's maker: ``env_config`` (default the recipe's) on the stream of ``spec``
    (default the recipe's randomisation), with the control period among its features when the
    recipe has ``period_feature``."""
    def make():
        from stable_baselines3.common.monitor import Monitor

        from pipealign.controllers.residual import ResidualLaw
        from pipealign.envs.pipe_align_env import PipeAlignEnv

        env = PipeAlignEnv(config=env_config or cfg.env)
        stream = ScenarioStream(env, spec or cfg.randomisation, master_seed, first, stride, cycle)
        law = None if cfg.residual is None else ResidualLaw(cfg.residual, env.rig_model())
        policy_env = PolicyInterface(stream, env.rig_model().speed_limit, cfg.history,
                                     env.dt if cfg.period_feature else None, law)
        return Monitor(policy_env) if monitor else policy_env
    return make


def _vec_env(cfg: TrainConfig, factories):
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    if cfg.train.vec_env == "subproc" and len(factories) > 1:
        return SubprocVecEnv(factories, start_method="spawn")
    return DummyVecEnv(factories)


def batched_training_env(cfg: TrainConfig):
    """The training stream's scenarios in one batched env (``train.vec_env: batched``): sub-env
    ``i``'s episode ``k`` is scenario ``i + n_envs * k``, as with single envs."""
    from stable_baselines3.common.vec_env import VecMonitor

    from pipealign.benchmarks.jobs.sb3_vec import BatchedPolicyVecEnv
    from pipealign.envs.vector_env import PipeAlignVectorEnv

    if cfg.randomisation.families:
        from pipealign.benchmarks.jobs.family_envs import family_training_env

        return VecMonitor(family_training_env(cfg))
    n, spec, seed = cfg.train.n_envs, cfg.randomisation, cfg.split.train_seed
    venv = PipeAlignVectorEnv(n, config=cfg.env, autoreset_mode="same-step")
    horizon_s = venv.horizon * venv.dt
    venv.scenario_stream = lambda i, k: training_scenario(spec, seed, i + n * k, horizon_s)
    return VecMonitor(BatchedPolicyVecEnv(venv, cfg.history, cfg.period_feature, cfg.residual))


def training_envs(cfg: TrainConfig):
    n = cfg.train.n_envs
    if cfg.train.vec_env == "batched":
        return batched_training_env(cfg)
    return _vec_env(cfg, [_env_factory(cfg, cfg.split.train_seed, i, n) for i in range(n)])


def evaluation_env(cfg: TrainConfig):
    """The held-out evaluation episodes in one ``VecMonitor`` (never a ``Monitor`` under it);
    with ``families``, of the families on the recipe's own env (the others' envs differ)."""
    from stable_baselines3.common.vec_env import DummyVecEnv, VecMonitor

    spec = cfg.randomisation
    if spec.families:
        spec = spec.model_copy(update={"families": [f for f in spec.families
                                                    if not f.env and f.band_mm is None]})
    return VecMonitor(DummyVecEnv([_env_factory(cfg, cfg.split.eval_seed, 0, 1,
                                                cfg.split.eval_episodes, monitor=False, spec=spec)]))


def sac_interface(cfg: TrainConfig, venv):
    """``venv`` as a SAC recipe's actions meet it: through its squashing
    (``controllers.sac_policy.SquashedActions``) unless that is the signed square, which the
    policy interface applies itself; any other algorithm's ``venv`` as it is."""
    if cfg.algorithm != "sac" or cfg.sac_.squashing == "signed-square":
        return venv
    from pipealign.controllers.sac_policy import SquashedActions

    return SquashedActions(venv, cfg.sac_.squashing)


def ppo_arguments(cfg: TrainConfig) -> dict:
    """PPO's (and RecurrentPPO's) hyperparameters of ``cfg`` as SB3 takes them."""
    p = cfg.ppo_
    lr = p.learning_rate if p.lr_schedule == "constant" else (lambda left: p.learning_rate * left)
    return {"learning_rate": lr, "n_steps": p.n_steps, "batch_size": p.batch_size,
            "n_epochs": p.n_epochs, "gamma": p.gamma, "gae_lambda": p.gae_lambda,
            "clip_range": p.clip_range, "ent_coef": p.ent_coef, "vf_coef": p.vf_coef,
            "max_grad_norm": p.max_grad_norm}


def build_model(cfg: TrainConfig, venv, seed: int):
    """A fresh model of ``cfg.algorithm`` on ``venv`` (its reward normalised, the features not:
    a running mean would break the symmetric networks' oddness)."""
    import torch
    from stable_baselines3.common.vec_env import VecNormalize

    from pipealign.controllers.ppo_policy import SymmetricPolicy

    common = {"seed": seed, "device": "cpu"}
    if cfg.algorithm == "sac":
        from stable_baselines3 import SAC

        from pipealign.controllers.sac_policy import SymmetricSACPolicy

        h = cfg.sac_
        venv = VecNormalize(sac_interface(cfg, venv), norm_obs=False, norm_reward=h.norm_reward,
                            gamma=h.gamma)
        kwargs = {"net_arch": list(h.net_arch), "log_std_init": h.log_std_init}
        if h.squashing != "signed-square":  # the older models' policy_kwargs as they were
            kwargs["squashing"] = h.squashing
        model = SAC(SymmetricSACPolicy, venv, learning_rate=h.learning_rate, buffer_size=h.buffer_size,
                    learning_starts=h.learning_starts, batch_size=h.batch_size, tau=h.tau,
                    gamma=h.gamma, train_freq=h.train_freq, gradient_steps=h.gradient_steps,
                    ent_coef=h.ent_coef, **common, policy_kwargs=kwargs)
        return model, venv
    p = cfg.ppo_
    venv = VecNormalize(venv, norm_obs=False, norm_reward=True, gamma=p.gamma)
    kwargs = {**ppo_arguments(cfg), **common}
    if cfg.algorithm == "recurrent_ppo":
        from sb3_contrib import RecurrentPPO

        r = cfg.recurrent_
        return RecurrentPPO("MlpLstmPolicy", venv, **kwargs, policy_kwargs={
            "net_arch": list(p.net_arch), "log_std_init": p.log_std_init,
            "lstm_hidden_size": r.lstm_hidden_size, "n_lstm_layers": r.n_lstm_layers}), venv
    from stable_baselines3 import PPO

    model = PPO(SymmetricPolicy, venv, **kwargs,
                policy_kwargs={"net_arch": list(p.net_arch), "log_std_init": p.log_std_init})
    if cfg.residual is not None:  # no correction at first: training starts from the law's score
        with torch.no_grad():
            model.policy.action_net.weight.zero_()
    return model, venv


def train(cfg: TrainConfig, out: Path, seed: int, resume: Path | None = None,
          progress: bool = True, argv: list[str] | None = None, extra_callbacks=(),
          curve=None, origin: dict | None = None) -> dict:
    """Train one seed into ``out`` (or continue from the checkpoint ``resume``); the run record.
    ``curve``: a ``curves.SplitScore`` (the learning curve; ``cfg.curve``'s by default);
    ``extra_callbacks``: more SB3 callbacks (a tuner's pruning); ``origin``: the provenance of
    the code this process loaded (taken once when it started: a later seed of the same
    process runs that code, whatever the tree holds by then), else taken now."""
    import torch
    from stable_baselines3.common.callbacks import CallbackList, EvalCallback
    from stable_baselines3.common.logger import configure
    from stable_baselines3.common.vec_env import VecNormalize

    from pipealign.benchmarks.running.provenance import provenance
    from pipealign.controllers.ppo import save_normalisation
    from pipealign.envs.files import atomic_write, strict_json

    if resume is not None and not Path(resume).is_file():  # before any environment is built
        raise ValueError(f"--resume: {resume} not found")
    if resume is not None and cfg.algorithm == "sac":
        raise ValueError("--resume: SAC's replay buffer is not checkpointed; train the seed anew")
    if resume is not None and cfg.imitation is not None:
        raise ValueError("--resume: a checkpoint of an imitation recipe has imitated already; "
                         "train the seed anew (or go on from it with a recipe without imitation)")
    if resume is not None and cfg.curve is not None and cfg.curve.keep == "best":
        raise ValueError("--resume: curve.keep: best chooses among the whole run's points, which a "
                         "resumed run did not score; train the seed anew")
    origin = origin or provenance(argv or [])  # before this run writes anything
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    for stale in ("model_last.zip", "vecnormalize_last.npz", "vecnormalize_last.pkl"):  # a keep: best run's
        (out / stale).unlink(missing_ok=True)
    shutil.rmtree(out / "curve_best", ignore_errors=True)
    torch.set_num_threads(cfg.train.torch_threads)  # the updates' threads; 1 by default
    n = cfg.train.n_envs
    venv = training_envs(cfg)
    eval_env = VecNormalize(sac_interface(cfg, evaluation_env(cfg)), norm_obs=False, norm_reward=False,
                            training=False)
    model, venv = _resume(cfg, Path(resume), venv) if resume is not None else build_model(cfg, venv, seed)
    model.set_logger(configure(str(out), ["csv", "tensorboard"]))
    if curve is None and cfg.curve is not None:
        from pipealign.benchmarks.jobs.curves import SplitScore

        curve = SplitScore.of(cfg)
    # SB3 counts callback frequencies in calls, one call per n_envs environment steps.
    callbacks = [
        checkpoints(max(cfg.train.checkpoint_freq // n, 1), out / "checkpoints", cfg.algorithm),
        EvalCallback(eval_env, n_eval_episodes=cfg.split.eval_episodes,
                     eval_freq=max(cfg.train.eval_freq // n, 1), log_path=str(out / "eval"),
                     deterministic=True, verbose=0),
    ]
    curve_points = curve.callback(out) if curve is not None else None
    if curve_points is not None:
        callbacks.append(curve_points)
    atomic_write(out / "config.json", strict_json(cfg.model_dump(mode="json"), indent=1))
    t0 = time.perf_counter()
    imitation = (_imitate(cfg, model, seed, curve_points, progress) if cfg.imitation is not None
                 else None)
    start_steps = model.num_timesteps
    model.learn(cfg.train.total_timesteps - start_steps if resume else cfg.train.total_timesteps,
                callback=CallbackList(callbacks + list(extra_callbacks)), progress_bar=progress,
                reset_num_timesteps=resume is None and imitation is None)
    wall = time.perf_counter() - t0
    steps = model.num_timesteps - (start_steps if imitation is None else 0)
    kept = curve.best if curve is not None else None  # curve.keep: best's point; the last beside it
    model.save(out / ("model_last.zip" if kept else "model.zip"))
    save_normalisation(venv, out / ("vecnormalize_last.npz" if kept else "vecnormalize.npz"))
    venv.close()
    eval_env.close()
    scoring = curve.seconds if curve is not None else 0.0
    record = {"seed": seed, "algorithm": cfg.algorithm, "history": cfg.history,
              "period_feature": cfg.period_feature,
              "families": [f.label for f in cfg.randomisation.families],
              "split": cfg.split.model_dump(), "tuned": cfg.tuned,
              "resumed_from": str(resume) if resume else None, "wall_time_s": round(wall, 1),
              "curve_scoring_s": round(scoring, 1), "training_time_s": round(wall - scoring, 1),
              "env_steps": int(steps), "steps_per_s": round(steps / max(wall - scoring, 1e-9), 1),
              "total_timesteps": int(model.num_timesteps), **origin}
    if imitation is not None:  # its env steps are the run's too: the budget counts them
        record["imitation"] = imitation
    if cfg.algorithm == "sac" and cfg.sac_.squashing != "signed-square":
        record["squashing"] = cfg.sac_.squashing  # the model's policy_kwargs have it too
    if curve is not None and curve.points:
        record["final_curve_score"] = curve.points[-1]["score"]
    if kept:
        for name in ("vecnormalize.npz", "model.zip"):  # the model last: a model.zip has its pair
            (out / "curve_best" / name).replace(out / name)
        shutil.rmtree(out / "curve_best", ignore_errors=True)
        record["kept"] = {"rule": "curve.keep: best", "env_steps": kept["env_steps"],
                          "score": round(kept["score"], 6)}
    atomic_write(out / "run.json", strict_json(record, indent=1))
    plot_training_curve(out)
    return record


def _imitate(cfg: TrainConfig, model, seed: int, curve_points, progress: bool) -> dict:
    """The warm start by imitation (``imitation.py``) before the RL: the model's step count
    starts past the imitation's env steps, and the learning curve's first point scores the
    imitated policy (a ``curve.keep: best`` run may keep it, if the RL after does not beat it)."""
    from pipealign.benchmarks.jobs.imitation import imitate, teacher_config

    record = imitate(cfg, model, seed, training_envs(teacher_config(cfg)), print if progress else None)
    model.num_timesteps = record["env_steps"]
    if curve_points is not None:
        curve_points.init_callback(model)
        curve_points.num_timesteps = model.num_timesteps
        curve_points.point()
    return record


def checkpoints(save_freq: int, folder: Path, prefix: str):
    """SB3's ``CheckpointCallback`` (the model every ``save_freq`` calls), the normalisation
    saved beside each model as ``<prefix>_vecnormalize_<N>_steps.npz`` instead of SB3's pickle."""
    from stable_baselines3.common.callbacks import CheckpointCallback

    from pipealign.controllers.ppo import save_normalisation

    class Checkpoints(CheckpointCallback):
        def _on_step(self) -> bool:
            super()._on_step()
            norm = self.model.get_vec_normalize_env()
            if self.n_calls % self.save_freq == 0 and norm is not None:
                save_normalisation(norm, Path(self._checkpoint_path("vecnormalize_", extension="npz")))
            return True

    return Checkpoints(save_freq, str(folder), name_prefix=prefix, save_vecnormalize=False)


def restored_normalisation(norm, venv):
    """A ``VecNormalize`` around ``venv`` with a saved :class:`~pipealign.controllers.ppo.Normalisation`'s
    switches and statistics (what ``VecNormalize.load`` restores from its pickle)."""
    from stable_baselines3.common.vec_env import VecNormalize

    out = VecNormalize(venv, training=norm.training, norm_obs=norm.norm_obs, norm_reward=norm.norm_reward,
                       clip_obs=norm.clip_obs, clip_reward=norm.clip_reward, gamma=norm.gamma,
                       epsilon=norm.epsilon)
    if norm.norm_obs:
        out.obs_rms.mean, out.obs_rms.var, out.obs_rms.count = (norm.obs_mean.copy(), norm.obs_var.copy(),
                                                                norm.obs_count)
    out.ret_rms.mean, out.ret_rms.var, out.ret_rms.count = (norm.ret_mean.copy(), norm.ret_var.copy(),
                                                            norm.ret_count)
    return out


def _resume(cfg: TrainConfig, checkpoint: Path, venv):
    """A checkpoint (``<algorithm>_<N>_steps.zip``) and its normalisation, attached to ``venv``:
    the ``.npz`` beside it, else an older run's ``.pkl`` (read with a warning: a pickle runs code)."""
    from pipealign.controllers.ppo import (
        NORMALISATION,
        PICKLED_NORMALISATION,
        algorithm_class,
        read_normalisation,
    )

    prefix = f"{cfg.algorithm}_"
    own = checkpoint.with_name(checkpoint.name.replace(prefix, f"{prefix}vecnormalize_", 1)
                               .replace("model_last", "vecnormalize_last"))
    candidates = [own.with_suffix(".npz"), own.with_suffix(".pkl"),
                  checkpoint.parent / NORMALISATION, checkpoint.parent / PICKLED_NORMALISATION]
    stats = next((c for c in candidates if c.is_file()), None)
    if stats is None:
        raise ValueError(f"--resume: no normalisation statistics beside {checkpoint}")
    try:
        venv = restored_normalisation(read_normalisation(stats), venv)
        # The config's hyperparameters, not the checkpoint's: a recipe that goes on from a
        # model with another rate (say) trains at its own.
        model = algorithm_class(cfg.algorithm).load(checkpoint, env=venv, device="cpu",
                                                    **ppo_arguments(cfg))
    except (ValueError, KeyError, EOFError, OSError) as exc:
        raise ValueError(f"--resume: cannot continue from {checkpoint}: {exc}") from exc
    return model, venv


def plot_training_curve(out: Path) -> None:
    """``training_curve.png``: training episodes' mean return and the held-out evaluations."""
    import csv

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.5, 3.6))
    progress = out / "progress.csv"
    if progress.is_file():
        with progress.open() as f:
            rows = [r for r in csv.DictReader(f) if r.get("rollout/ep_rew_mean")]
        if rows:
            ax.plot([float(r["time/total_timesteps"]) for r in rows],
                    [float(r["rollout/ep_rew_mean"]) for r in rows], label="training episodes")
    evals = out / "eval" / "evaluations.npz"
    if evals.is_file():
        with np.load(evals, allow_pickle=False) as z:
            ax.errorbar(z["timesteps"], z["results"].mean(axis=1), yerr=z["results"].std(axis=1),
                        fmt="o-", ms=3, capsize=2, label="held-out evaluation")
    ax.set(xlabel="environment steps", ylabel="episode return", title=f"training: {out.name}")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "training_curve.png", dpi=110)
    plt.close(fig)


def train_command(args) -> int:
    """``pipealign train``: load the config (every error before training starts), train each seed."""
    overrides = list(args.set or [])
    if args.n_envs is not None:
        overrides.append(f"train.n_envs={args.n_envs}")
    cfg = load_train_config(args.config, overrides)  # every error before training starts
    seeds = args.seed or cfg.train.seeds
    if args.resume and len(seeds) != 1:
        raise ValueError("--resume continues one run: give exactly one --seed")
    if args.resume and cfg.train.resume_from:
        raise ValueError(f"--resume: the config resumes each seed already (train.resume_from "
                         f"{cfg.train.resume_from!r}); give one or the other")
    resumes = {s: Path(args.resume) if args.resume else cfg.train.resumed(s) for s in seeds}
    missing = [str(r) for r in resumes.values() if r is not None and not r.is_file()]
    if missing:  # every seed's, before any trains
        raise ValueError(f"{'--resume' if args.resume else 'train.resume_from'}: "
                         f"{', '.join(missing)} not found")
    out = Path(args.out or Path("runs") / "train" / cfg.name)
    from pipealign.benchmarks.running.provenance import provenance

    # Once, before any seed: every seed of this process runs the code loaded now, and its
    # record says so even if the tree changes while the seeds train.
    origin = provenance(["pipealign", *args.argv])
    for seed in seeds:
        rec = train(cfg, out / f"seed{seed}", seed, resumes[seed],
                    progress=not args.no_progress, argv=["pipealign", *args.argv], origin=origin)
        print(f"seed {seed}: {rec['env_steps']} steps in {rec['wall_time_s']:.0f} s "
              f"({rec['steps_per_s']:.0f} steps/s) -> {out / f'seed{seed}'}")
    return 0
