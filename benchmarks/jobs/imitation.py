"""A policy warm-started by imitation of a classical teacher: DAgger with the teacher relabelling.

DAgger (Ross, Gordon & Bagnell, AISTATS 2011) on the recipe's own batched training envs
(``training.training_envs``: every family, as the RL sees them). The teacher (``imitation.teacher``,
the tuned MPC say) runs beside every sub-env as a residual's law does (one controller per row,
``controllers/residual.py`` ``ResidualLaw``), on the same observations as the policy. Iteration
0 rolls out the teacher; every later iteration rolls out the policy as it stands, and the
teacher says what it would have commanded on each state the policy reached. After each
iteration the policy's mean action is fitted (squared error) to the teacher's on every state
gathered so far. Cloning the teacher's own rollouts alone fails here: a policy that sees its
previous command learns to repeat it, and on its own states it stalled tens of millimetres off
the axis (docs/training.md).

The teacher's command is mapped into the policy's action space through the signed square's
inverse (``ppo_features.command_of_action``), so the fitted policy commands what the teacher
would. A teacher whose plant estimate runs on its own last command (MPC's ``u_prev``) is told
the command that ran instead, so its state estimate follows the rollout, not its own advice.

Only the actor is fitted; the critic and the action's spread stay as built, for the RL after.
Nothing of the teacher runs in the trained policy: the entry is labelled for its warm start
(docs/training.md), not passed off as a pure one.
"""

from __future__ import annotations

import time

import numpy as np
import torch

from pipealign.benchmarks.spec.train_config import TrainConfig
from pipealign.controllers.ppo_policy import deterministic_action


def _rows(venv) -> list:
    """The batched env's parts, each with its rows' teacher (``BatchedPolicyVecEnv.residual``)."""
    return list(getattr(venv, "parts", [venv]))


def teacher_action(law_command: np.ndarray, speed_limit: np.ndarray) -> np.ndarray:
    """The policy action whose command (the signed square times the limit) is the teacher's."""
    c = np.clip(law_command / speed_limit, -1.0, 1.0)
    return (np.sign(c) * np.sqrt(np.abs(c))).astype(np.float32)


def follow(law, executed: np.ndarray) -> None:
    """Tell a teacher the command that ran (MPC propagates its estimate with ``u_prev``)."""
    if hasattr(law, "u_prev"):
        law.u_prev = np.array(executed, np.float64)


def teacher_config(cfg: TrainConfig) -> TrainConfig:
    """``cfg`` with its teacher as a residual's law: its training envs (``training_envs``) run
    the teacher beside every sub-env, the env the DAgger rolls out in."""
    return cfg.model_copy(update={"residual": cfg.imitation.as_law()})


def _fit(policy, optimiser, shuffle, x: np.ndarray, y: np.ndarray, spec) -> float:
    """``spec.epochs`` passes of minibatches fitting the policy's mean action to ``y`` on ``x``;
    the last pass's mean squared error."""
    x, y = torch.from_numpy(x), torch.from_numpy(y)
    loss = 0.0
    for _ in range(spec.epochs):
        order = torch.randperm(len(x), generator=shuffle)
        total = 0.0
        for i in range(0, len(x), spec.batch_size):
            idx = order[i:i + spec.batch_size]
            features = policy.extract_features(x[idx], policy.pi_features_extractor)
            mean = policy.action_net(policy.mlp_extractor.forward_actor(features))
            # Past the box the command saturates: fitting beyond it would buy nothing.
            batch_loss = ((mean.clamp(-1.2, 1.2) - y[idx]) ** 2).mean()
            optimiser.zero_grad()
            batch_loss.backward()
            optimiser.step()
            total += float(batch_loss.detach()) * len(idx)
        loss = total / len(x)
    return loss


def imitate(cfg: TrainConfig, model, seed: int, env, say=None) -> dict:
    """Fit ``model``'s policy (a PPO of ``cfg``) to ``cfg.imitation``'s teacher by DAgger in
    ``env`` (the training envs of :func:`teacher_config`; closed here); the record of what it
    ran (env steps, states, the fit's last loss per iteration, seconds). ``say``: a line per
    iteration (minutes each on 2 cores), for a run that shows its progress."""
    spec = cfg.imitation
    venv = env.venv  # under SB3's VecMonitor: the batched env, or its families side by side
    parts = _rows(venv)
    limit = np.concatenate([np.full((p.num_envs, 1), p.speed_limit) for p in parts])
    policy = model.policy
    actor = [p for n, p in policy.named_parameters()
             if p.requires_grad and not n.startswith(("value_net", "mlp_extractor.value")) and n != "log_std"]
    optimiser = torch.optim.Adam(actor, lr=spec.learning_rate)
    shuffle = torch.Generator().manual_seed(seed)
    states, targets, record = [], [], {"iterations": []}
    t0 = time.perf_counter()
    try:
        venv.seed(seed)
        obs = venv.reset()
        for it in range(spec.iterations):
            for _ in range(spec.steps):
                law = np.concatenate([p.law_commands for p in parts])  # the teacher, this frame
                states.append(obs.copy())
                targets.append(teacher_action(law, limit))
                if it == 0:
                    ran = law
                else:  # the policy's own command runs, whatever the teacher would have done
                    a = np.clip(deterministic_action(policy, torch.from_numpy(obs)).numpy(), -1.0, 1.0)
                    ran = np.clip(a * np.abs(a) * limit, -limit, limit)
                row = 0
                for p in parts:
                    p.command_async(ran[row:row + p.num_envs])
                    for law_ctl in p.residual.laws:
                        follow(law_ctl, ran[row])
                        row += 1
                obs, _, _, _ = venv.step_wait()
            loss = _fit(policy, optimiser, shuffle, np.concatenate(states), np.concatenate(targets), spec)
            record["iterations"].append({"states": int(sum(len(s) for s in states)), "loss": round(loss, 6),
                                         "rolled_out_by": "teacher" if it == 0 else "policy"})
            if say is not None:
                n = record["iterations"][-1]["states"]
                say(f"imitation: iteration {it + 1} of {spec.iterations}, {n:,} states, "
                    f"loss {loss:.5f}, {time.perf_counter() - t0:.0f} s")
    finally:
        env.close()
    record |= {"teacher": spec.teacher, "env_steps": int(spec.iterations * spec.steps * venv.num_envs),
               "wall_time_s": round(time.perf_counter() - t0, 1)}
    return record
