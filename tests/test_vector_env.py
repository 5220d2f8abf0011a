"""The batched env (``envs/vector_env.py``): N single envs' results to the bit, autoreset,
seeding, refusals, the SB3 adapter."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import pipealign  # noqa: F401  (registers PipeAlign-v0)
from pipealign.envs.pipe_align_env import PipeAlignEnv
from pipealign.envs.vector_env import PipeAlignVectorEnv
from pipealign.envs.world.scenario import (
    ActuatorStall,
    DroppedFrames,
    ExtraLatency,
    LaserPowerDrop,
    Misalignment,
    Occlusion,
    PlantDeviation,
    Ramp,
    Randomisation,
    RandomWalk,
    Scenario,
    Step,
    Vibration,
    randomised_scenario,
)

ENV = dict(sensing="fast", resolution=640, horizon_steps=120)


def scenarios(n: int) -> list[Scenario]:
    out = [randomised_scenario(Randomisation(calibration_probability=0.5), 3, i, 2.4)
           for i in range(n - 1)]
    out.append(Scenario(
        id="every-kind", initial_offset_mm=(120.0, -80.0),
        disturbances=(Step(t_s=0.6, delta_mm=(30, 40)), Ramp(t_s=0.8, duration_s=0.5, delta_mm=(-20, 10)),
                      Vibration(t_s=0.2, amplitude_mm=(0.5, 0.3), frequency_hz=3.0, phase_rad=0.2),
                      RandomWalk(t_s=0.1, sigma_mm_per_sqrt_s=2.0, seed=7)),
        faults=(DroppedFrames(t_s=0.2, duration_s=0.5, probability=0.3, seed=3),
                Occlusion(t_s=0.1, duration_s=1.0, arc_deg=(300.0, 40.0)),
                LaserPowerDrop(t_s=1.2, duration_s=0.2, scale=0.1),
                Misalignment(camera_rotation_deg=(0.3, -0.2, 0.1), laser_pitch_deg=0.4),
                ActuatorStall(t_s=1.5, duration_s=0.2, axis=1),
                ExtraLatency(t_s=1.8, duration_s=0.3, steps=2)),
        noise_seed=11, plant_seed=12, noise_scale=1.3))
    return out


def _policy(obs_centre, k):
    return -2.5 * np.asarray(obs_centre, float) + np.array([np.sin(k * 0.1), 0.0]) * 30


def _same(a, b):
    np.testing.assert_array_equal(np.asarray(a), np.asarray(b))


@pytest.mark.parametrize("overrides", [{}, {"lunette": {"backlash_mm": 1.0, "deadband_mm_s": 0.5,
                                                         "command_delay_steps": 2},
                                            "reward": {"log_weight": 0.3}, "max_lost_steps": 5}])
def test_bit_identical_to_single_envs_across_an_autoreset(overrides):
    _against_single_envs(scenarios(6), overrides)


def test_each_sub_env_steps_its_own_true_lunette_to_the_bit():
    """Plant deviations (a scenario's true lunette: lag, speed limit, motor gain, command
    delay, backlash, deadband, stiction) side by side with the nominal plant in one batched env,
    as single envs step them: the families of training run batched."""
    base = scenarios(3)
    deviations = [PlantDeviation(tau_scale=2.5, speed_limit_scale=0.8, motor_gain=1.15,
                                 extra_command_delay_steps=2),
                  PlantDeviation(backlash_mm=1.5, deadband_mm_s=2.0, stiction_mm_s=3.0,
                                 motor_gain=0.85),
                  PlantDeviation(tau_scale=0.5, extra_command_delay_steps=4, stiction_mm_s=1.0)]
    scs = [*base, *(sc.model_copy(update={"plant": d, "id": f"{sc.id}-plant{k}"})
                    for k, (sc, d) in enumerate(zip(base, deviations, strict=True)))]
    _against_single_envs(scs, {"lunette": {"command_delay_steps": 1}})


def _against_single_envs(scs, overrides):
    n = len(scs)
    singles = [PipeAlignEnv(**ENV, **overrides) for _ in range(n)]
    venv = gym.make_vec("PipeAlign-v0", num_envs=n, vectorization_mode="vector_entry_point",
                        **ENV, **overrides)
    assert isinstance(venv.unwrapped, PipeAlignVectorEnv)
    vobs, _ = venv.reset(seed=4, options={"scenario": scs})
    sobs = [e.reset(seed=4 + i, options={"scenario": scs[i]})[0] for i, e in enumerate(singles)]
    pending = [False] * n  # a single env that ended is reset at the vector env's next step
    ends = 0
    for k in range(200):  # beyond the 120-step horizon: every env resets at least once
        for key in vobs:
            _same(vobs[key], np.stack([o[key] for o in sobs]))
        actions = np.stack([_policy(o["centre_mm"], k) for o in sobs])
        vobs, vr, vterm, vtrunc, info = venv.step(actions)
        for i, e in enumerate(singles):
            if pending[i]:
                sobs[i], _ = e.reset(options={"scenario": scs[(i + 1) % n]})
                r, term, trunc = 0.0, False, False
                pending[i] = False
            else:
                sobs[i], r, term, trunc, sinfo = e.step(actions[i])
                _same(info["true_centre_mm"][i], sinfo["true_centre_mm"])
                assert info["failure"][i] == sinfo["failure"]
                pending[i] = term or trunc
                ends += term or trunc
            assert vr[i] == r and vterm[i] == term and vtrunc[i] == trunc, (k, i)
        if k == 0:  # the next episodes: each env's next scenario
            venv.unwrapped.scenario_stream = lambda i, ep: scs[(i + 1) % n]
    assert ends >= n


def test_random_scenarios_are_seeded_per_sub_env():
    venv = PipeAlignVectorEnv(3, scenario="random", **ENV)
    obs, info = venv.reset(seed=10)
    single = PipeAlignEnv(scenario="random", **ENV)
    for i in range(3):
        o, _ = single.reset(seed=10 + i)
        _same(obs["centre_mm"][i], o["centre_mm"])
    again, _ = PipeAlignVectorEnv(3, scenario="random", **ENV).reset(seed=10)
    _same(obs["centre_mm"], again["centre_mm"])
    other, _ = venv.reset(seed=11)
    assert not np.array_equal(other["centre_mm"], obs["centre_mm"])


def test_next_step_autoreset_ignores_the_action_and_same_step_reports_the_last_obs():
    venv = PipeAlignVectorEnv(2, horizon_steps=3, sensing="fast", resolution=640)
    first, _ = venv.reset(seed=0)
    for _ in range(3):
        obs, r, term, trunc, _ = venv.step(np.zeros((2, 2)))
    assert trunc.all() and not term.any()
    obs, r, term, trunc, info = venv.step(np.full((2, 2), 50.0))  # the reset step
    _same(r, [0.0, 0.0])
    _same(obs["centre_mm"], first["centre_mm"])
    assert not (term | trunc).any() and (info["step"] == 0).all()
    same = PipeAlignVectorEnv(2, horizon_steps=3, sensing="fast", resolution=640,
                              autoreset_mode="same-step")
    same.reset(seed=0)
    for _ in range(3):
        obs, r, term, trunc, info = same.step(np.zeros((2, 2)))
    assert trunc.all() and info["_final_obs"].all()
    _same(obs["centre_mm"], first["centre_mm"])
    assert (info["final_info"]["step"] == 3).all() and (info["step"] == 0).all()


@pytest.mark.parametrize("field, overrides", [
    ("sensing", {"sensing": "image"}), ("image_observation", {"image_observation": True}),
    ("calibration", {"calibration": "snapshot"})])
def test_refuses_what_it_cannot_batch_naming_the_field(field, overrides):
    with pytest.raises(ValueError, match=field):
        PipeAlignVectorEnv(2, **{**ENV, **overrides})


def test_bad_input_names_the_argument():
    with pytest.raises(ValueError, match="num_envs"):
        PipeAlignVectorEnv(0, **ENV)
    venv = PipeAlignVectorEnv(2, **ENV)
    with pytest.raises(ValueError, match="seed"):
        venv.reset(seed=[1, 2, 3])
    with pytest.raises(ValueError, match="scenario"):
        venv.reset(options={"scenario": scenarios(3)})
    venv.reset(seed=0)
    with pytest.raises(ValueError, match="actions"):
        venv.step(np.zeros((3, 2)))
    with pytest.raises(ValueError, match="actions"):
        venv.step(np.array([[np.nan, 0.0], [0.0, 0.0]]))


def test_render_call_and_get_attr():
    venv = PipeAlignVectorEnv(2, render_mode="rgb_array", **ENV)
    venv.reset(seed=0)
    frame = venv.render()
    assert frame.shape == (640, 640, 3) and frame.dtype == np.uint8
    assert venv.get_attr("horizon") == (120, 120)
    assert venv.call("rig_model")[0].speed_limit == venv.u_max


def test_sb3_adapter_steps_and_reports_episode_ends():
    from stable_baselines3.common.vec_env import VecMonitor

    from pipealign.benchmarks.jobs.sb3_vec import BatchedPolicyVecEnv
    from pipealign.controllers.ppo_features import N_FEATURES

    venv = VecMonitor(BatchedPolicyVecEnv(PipeAlignVectorEnv(
        3, autoreset_mode="same-step", **{**ENV, "horizon_steps": 5})))
    venv.seed(0)
    obs = venv.reset()
    assert obs.shape == (3, N_FEATURES) and obs.dtype == np.float32
    for _ in range(5):
        obs, rewards, dones, infos = venv.step(np.full((3, 2), -0.2, np.float32))
    assert dones.all() and all(i["TimeLimit.truncated"] for i in infos)
    assert all(i["terminal_observation"].shape == (N_FEATURES,) and i["episode"]["l"] == 5
               for i in infos)
    assert (obs[:, 7] == 0).all()  # the next episode's first observation: age 0
    with pytest.raises(ValueError, match="autoreset_mode"):
        BatchedPolicyVecEnv(PipeAlignVectorEnv(2, **ENV))


def test_random_walks_stay_right_when_their_pool_is_compacted():
    """Each episode a new random walk: the pool of their paths is compacted once it holds four
    per sub-env, and the walks other sub-envs still read keep their paths (before, the pool
    was emptied, and a sub-env in mid-episode read another's path, or past the pool's end).
    Sub-env 0 drives into the travel limit within a step or two, so it takes walk after walk
    while the others hold theirs."""
    n, horizon = 3, 12

    def scenario(i, k):
        return Scenario(id=f"walk-{i}-{k}", initial_offset_mm=(448.0 if i == 0 else 5.0 * i, -3.0),
                        disturbances=(RandomWalk(t_s=0.0, sigma_mm_per_sqrt_s=20.0, seed=100 * i + k),),
                        noise_seed=i, plant_seed=k)

    env = dict(sensing="fast", resolution=640, horizon_steps=horizon)
    venv = PipeAlignVectorEnv(n, autoreset_mode="same-step", scenario_stream=scenario, **env)
    venv.reset(seed=0)
    singles = [PipeAlignEnv(**env) for _ in range(n)]
    episode = [0] * n
    for i, e in enumerate(singles):
        e.reset(options={"scenario": scenario(i, 0)})
    actions = np.zeros((n, 2))
    actions[0] = (100.0, 0.0)
    pool_sizes = set()
    for _ in range(horizon * 8):
        _, _, term, trunc, info = venv.step(actions)
        pool_sizes.add(len(venv.paths))
        for i, e in enumerate(singles):
            _, _, t, tr, sinfo = e.step(actions[i])
            assert bool(term[i] or trunc[i]) == (t or tr)
            np.testing.assert_array_equal(info["final_info"]["true_centre_mm"][i] if t or tr
                                          else info["true_centre_mm"][i], sinfo["true_centre_mm"])
            if t or tr:
                episode[i] += 1
                e.reset(options={"scenario": scenario(i, episode[i])})
    assert max(pool_sizes) <= 4 * n + 1 and episode[0] > 4 * n and episode[1:] == [8, 8]
