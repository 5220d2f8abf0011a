"""The ``settle`` reward (envs/config.py) pays for what the suite scores (issue 40, item 1).

From every start the training distribution draws, approaching (a saturated P law) returns more
than fleeing into the travel limit or doing nothing, with every shipped recipe's discount (the
tail of a truncated episode bootstrapped as a critic would); the old ``measured`` reward pays
fleeing more for some. Scripted policies' returns rank as their suite scores do.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import yaml
from scipy.stats import spearmanr

from pipealign.benchmarks.analysis.aggregate import segment_score
from pipealign.benchmarks.analysis.metrics import settling_time
from pipealign.benchmarks.jobs.tune import split_config
from pipealign.benchmarks.running.runner import oracle_bounds
from pipealign.benchmarks.spec.config import load_bench_config
from pipealign.benchmarks.spec.scenarios import variant_scenarios, variants
from pipealign.benchmarks.spec.train_config import load_train_config
from pipealign.controllers import make_controller
from pipealign.envs.config import RewardConfig, load_env_config
from pipealign.envs.pipe_align_env import PipeAlignEnv
from pipealign.envs.vector_env import PipeAlignVectorEnv
from pipealign.envs.world.scenario import Scenario

ROOT = Path(__file__).resolve().parents[1]
SUITE_RECIPE = ROOT / "configs" / "ppo_suite.yaml"
SETTLE = {"kind": "settle", "band_mm": 1.0, "dwell_s": 1.0}
GAIN = 5.0  # the saturated P law's gain, 1/s (the tuned PID-PBVS is a P law of 4.8 /s)


def recipe_gammas() -> list[float]:
    """The discount of every shipped training recipe (its ``tuned`` parameters laid over it)."""
    out = set()
    for path in sorted([*ROOT.glob("configs/ppo*.yaml"), *ROOT.glob("configs/sac*.yaml")]):
        cfg = load_train_config(path)
        out.add(cfg.sac_.gamma if cfg.algorithm == "sac" else cfg.ppo_.gamma)
    return sorted(out)


def training_starts() -> list[tuple[float, float]]:
    """Starts on the axes and the diagonals, from a few millimetres to the largest radius the
    suite's training distribution draws (its offsets' disc or a condition's larger offsets)."""
    spec = load_train_config(SUITE_RECIPE).randomisation
    largest = max([spec.radius_mm, *(c.offset_radius_mm[1] for c in getattr(spec, "conditions", [])
                                     if c.offset_radius_mm is not None)])
    radii = [5.0, 50.0, 150.0, 300.0, largest]
    angles = np.arange(8) * math.pi / 4
    return [(r * math.cos(a), r * math.sin(a)) for r in radii for a in angles]


def _p_law(obs):
    return np.clip(-GAIN * obs["centre_mm"], -100.0, 100.0)


def _flee(obs):
    return 100.0 * np.sign(obs["centre_mm"])


def _nothing(obs):
    return np.zeros_like(obs["centre_mm"])


def batched_returns(reward: dict, starts, policy, gammas) -> dict[float, np.ndarray]:
    """Per discount, each start's discounted return over a training episode (the recipe's env,
    nominal conditions) under ``policy``; a truncated episode's tail bootstrapped as a critic
    would, its last reward forever."""
    env_cfg = load_env_config(load_train_config(SUITE_RECIPE).env, reward=reward)
    n = len(starts)
    venv = PipeAlignVectorEnv(n, config=env_cfg)
    obs, _ = venv.reset(options={"scenario": [Scenario(id=f"start{i}", initial_offset_mm=s)
                                              for i, s in enumerate(starts)]})
    rewards, alive = np.zeros((venv.horizon, n)), np.ones(n, bool)
    ended_by = np.zeros(n, int)  # 1 terminated, 2 truncated
    for t in range(venv.horizon):
        obs, r, term, trunc, _ = venv.step(policy(obs))
        rewards[t] = np.where(alive, r, 0.0)
        ended_by[alive & term], ended_by[alive & trunc] = 1, 2
        alive &= ~(term | trunc)
        if not alive.any():
            break
    venv.close()
    assert (ended_by > 0).all()
    last = np.array([rewards[np.flatnonzero(rewards[:, i])[-1], i] if rewards[:, i].any() else 0.0
                     for i in range(n)])
    out = {}
    for g in gammas:
        powers = g ** np.arange(venv.horizon)
        tail = np.where(ended_by == 2, g ** venv.horizon * last / (1 - g), 0.0)
        out[g] = powers @ rewards + tail
    return out


def test_the_default_reward_is_the_measured_one_and_records_as_before():
    assert RewardConfig().kind == "measured"
    assert "kind" not in RewardConfig().model_dump()  # committed configs hash as before
    assert RewardConfig(kind="settle").model_dump()["kind"] == "settle"
    with pytest.raises(ValueError, match="band_mm: acts only with kind 'settle'"):
        load_env_config(reward={"band_mm": 0.2})


def test_approaching_pays_more_than_fleeing_or_nothing_for_every_recipe_discount():
    gammas, starts = recipe_gammas(), training_starts()
    assert {0.95, 0.98, 0.99} <= set(gammas)
    new = {name: batched_returns(SETTLE, starts, pol, gammas)
           for name, pol in (("approach", _p_law), ("flee", _flee), ("nothing", _nothing))}
    for g in gammas:
        for k, start in enumerate(starts):
            a, f, z = (new[name][g][k] for name in ("approach", "flee", "nothing"))
            assert a > f and a > z, (g, start, a, f, z)
    old_reward = load_train_config(SUITE_RECIPE).env.reward.model_dump()
    old = {name: batched_returns(old_reward, starts, pol, gammas)
           for name, pol in (("approach", _p_law), ("flee", _flee))}
    paid_to_flee = [(g, starts[k]) for g in gammas for k in range(len(starts))
                    if old["flee"][g][k] > old["approach"][g][k]]
    assert paid_to_flee  # the committed models' reward paid fleeing more (issue 40)


def test_a_failure_costs_more_than_the_rest_of_the_episode_outside_the_band():
    env = PipeAlignEnv(load_train_config(SUITE_RECIPE).env, reward=SETTLE)
    obs, _ = env.reset(options={"scenario": Scenario(id="far", initial_offset_mm=(420.0, 0.0))})
    steps, rewards = 0, []
    while True:
        obs, r, term, trunc, info = env.step(_flee(obs))
        steps, rewards = steps + 1, [*rewards, r]
        if term or trunc:
            break
    assert term and info["failure"] == "travel limit hit"
    assert rewards[-1] - rewards[-2] < -(env.horizon - steps)  # each step outside the band costs <= 2


def test_the_batched_env_pays_the_single_envs_settle_reward_to_the_bit():
    env_cfg = load_env_config(load_train_config(SUITE_RECIPE).env, reward=SETTLE)
    starts = [(300.0, 300.0), (-420.0, 0.0)]
    scenarios = [Scenario(id=f"s{i}", initial_offset_mm=s) for i, s in enumerate(starts)]
    venv = PipeAlignVectorEnv(2, config=env_cfg)
    obs, _ = venv.reset(options={"scenario": scenarios})
    rows = []
    for _ in range(120):
        obs, r, *_ = venv.step(_p_law(obs))
        rows.append(r)
    batched = np.array(rows)
    env = PipeAlignEnv(env_cfg)
    for i, sc in enumerate(scenarios):
        o, _ = env.reset(options={"scenario": sc})
        single = []
        for _ in range(120):
            o, r, *_ = env.step(_p_law(o))
            single.append(r)
        assert np.array_equal(np.array(single), batched[:, i])


# --------------------------------------------------------------------------- ranking

class _Scripted:
    """A law of the observation alone, as the suite's runner would call it."""

    wants_teaching = False

    def __init__(self, law):
        self.law = law

    def act(self, obs):
        return self.law(obs)


def _tuned(name: str) -> dict:
    return yaml.safe_load((ROOT / "configs" / "tuned" / "suite" / f"{name}.yaml").read_text())["params"]


POLICIES = {
    **{f"P {k:g}/s": ("pid_pbvs", {"gains": "manual", "kp": k}) for k in (0.3, 1.0, 2.0, 10.0)},
    "do nothing": _nothing, "flee": _flee,
    **{f"tuned {n}": (n, _tuned(n)) for n in ("pid_pbvs", "ibvs", "mpc")},
}


def _controller(policy, rig):
    if callable(policy):
        return _Scripted(policy)
    name, config = policy
    return make_controller(name, rig, config)


def tuning_split(tasks: dict[str, int]):
    """The suite's tuning split (fast sensing) with the tasks named, each with its first scenarios."""
    split = split_config(load_bench_config(ROOT / "configs" / "tune_suite.yaml"), "pid_pbvs")
    doc = split.record()
    doc["variants"] = [v for v in doc["variants"] if v["label"] in tasks]
    doc["scenarios"]["n"] = max(tasks.values())
    split = type(split).model_validate(doc)
    return split, {v.label: variant_scenarios(split, v)[:tasks[v.label]] for v in variants(split)}


#: The time-optimal bounds (s) of the fast ranking's 3 scenarios (``oracle_bounds``, a bisection
#: of linear programs: 10 s on one core; the slow test checks these against it).
FAST_BOUNDS = {("nominal", "random-0000"): [2.06, 1.16], ("large-offsets", "random-0000"): [3.66, 1.16],
               ("large-offsets", "random-0001"): [4.1, 1.7]}
#: 3 scenarios: the large offsets (where the old reward paid fleeing, ranking it first) and nominal.
FAST_TASKS = {"nominal": 1, "large-offsets": 2}


def returns_and_scores(tasks: dict[str, int], policies: dict, reward: dict | None = None,
                       bounds: dict | None = None) -> tuple[list[float], list[float]]:
    """Each policy's mean undiscounted return (``reward``, else ``settle`` with the task's band and
    dwell) and mean suite score (bound / settling time with the dwell, 0 when censored or
    failed) over the first ``tasks[label]`` scenarios of each task of the suite's tuning split,
    fast sensing: every policy on every scenario in one batched env per task (the single env's
    observations and rewards to the bit)."""
    split, scenarios = tuning_split(tasks)
    bounds = bounds or oracle_bounds(split)
    returns, scores = {k: [] for k in policies}, {k: [] for k in policies}
    for var in variants(split):
        band, dwell = split.band_mm(var.label), split.metrics.dwell_s
        env_cfg = load_env_config(split.variant_env(var), reward=reward or {
            "kind": "settle", "band_mm": band, "dwell_s": dwell})
        rows = [(name, sc) for name in policies for sc in scenarios[var.label]]
        n = len(rows)
        venv = PipeAlignVectorEnv(n, config=env_cfg)
        horizon_s = venv.horizon * venv.dt
        obs, _ = venv.reset(options={"scenario": [sc for _, sc in rows]})
        ctrls = [_controller(policies[name], venv.rig_model()) for name, _ in rows]
        t, e = np.zeros((venv.horizon, n)), np.zeros((venv.horizon, n))
        ret, alive, failed = np.zeros(n), np.ones(n, bool), np.zeros(n, bool)
        for k in range(venv.horizon):
            u = np.array([c.act({key: v[i] for key, v in obs.items()}) for i, c in enumerate(ctrls)])
            obs, r, term, trunc, info = venv.step(u)
            ret += np.where(alive, r, 0.0)
            t[k], e[k] = info["t_s"], info["true_error_mm"]
            failed |= alive & term
            alive &= ~(term | trunc)
        venv.close()
        for i, (name, sc) in enumerate(rows):
            starts = sc.segment_starts_s(horizon_s)
            ends = [*starts[1:], horizon_s + 1e-9]
            seg = [0.0 if failed[i] else segment_score(settling_time(t[:, i], e[:, i], s0, s1,
                                                                     band, dwell), b)
                   for s0, s1, b in zip(starts, ends, bounds[(var.label, sc.id)], strict=False)
                   if math.isfinite(b)]
            returns[name].append(ret[i])
            scores[name].append(float(np.mean(seg)))
    return ([float(np.mean(v)) for v in returns.values()],
            [float(np.mean(v)) for v in scores.values()])


def test_returns_rank_scripted_policies_as_their_scores_do_fast():
    fast = {k: POLICIES[k] for k in ("P 0.3/s", "P 1/s", "P 2/s", "P 10/s", "do nothing", "flee",
                                     "tuned pid_pbvs", "tuned ibvs")}
    returns, scores = returns_and_scores(FAST_TASKS, fast, bounds=FAST_BOUNDS)
    assert spearmanr(returns, scores).statistic >= 0.9, dict(zip(fast, zip(returns, scores,
                                                                           strict=True), strict=True))


@pytest.mark.slow
def test_returns_rank_scripted_policies_as_their_scores_do():
    split, _ = tuning_split(FAST_TASKS)
    bounds = oracle_bounds(split)
    assert {k: bounds[k] for k in FAST_BOUNDS} == FAST_BOUNDS
    returns, scores = returns_and_scores({"nominal": 6, "large-offsets": 6}, POLICIES)
    assert spearmanr(returns, scores).statistic >= 0.9, dict(zip(POLICIES, zip(returns, scores,
                                                                               strict=True), strict=True))


FINE = {**SETTLE, "fine_weight": 2.0, "fine_mm": 0.2}


def test_the_fine_error_potential_pulls_inside_the_band_and_only_shapes():
    assert "fine_weight" not in RewardConfig(kind="settle").model_dump()  # off: hashes as before
    with pytest.raises(ValueError, match="fine_weight: acts only with kind 'settle'"):
        load_env_config(reward={"fine_weight": 1.0})
    plain, fine = (RewardConfig(**r).settle(100.0, 0.02, 300) for r in (SETTLE, FINE))
    for reward in (plain, fine):
        reward.start(0.8, 0.0)
    # Inside the band the settle reward is flat; the fine potential pays the step toward the axis.
    assert plain.step(0.1, 0.0, False) == plain.step(0.1, 0.0, False) == -1.0
    assert fine.step(0.1, 0.0, False) - (-1.0) == pytest.approx(2.0 * (math.log1p(4.0) - math.log1p(0.5)))
    # Potential-based: over a whole path, the two rewards differ by the potential's ends alone.
    path = [(50.0, -20.0), (10.0, 3.0), (0.5, 0.2), (2.0, 0.0), (0.05, 0.0)]
    for reward in (plain, fine):
        reward.start(120.0, 40.0)
    gap = sum(fine.step(x, y, False) - plain.step(x, y, False) for x, y in path)
    assert gap == pytest.approx(-2.0 * (math.log1p(0.05 / 0.2) - math.log1p(math.hypot(120, 40) / 0.2)))


def test_approaching_pays_more_than_fleeing_under_the_fine_error_potential_too():
    gammas, starts = recipe_gammas(), training_starts()
    new = {name: batched_returns(FINE, starts, pol, gammas)
           for name, pol in (("approach", _p_law), ("flee", _flee), ("nothing", _nothing))}
    for g in gammas:
        a, f, z = (new[name][g] for name in ("approach", "flee", "nothing"))
        assert (a > f).all() and (a > z).all(), g
