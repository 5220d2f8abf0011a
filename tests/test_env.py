import hashlib
import math
import pickle
import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest

import pipealign  # noqa: F401  (registers PipeAlign-v0)
from pipealign.envs.config import load_env_config
from pipealign.envs.pipe_align_env import PipeAlignEnv
from pipealign.envs.world.scenario import (
    ActuatorStall,
    DroppedFrames,
    ExtraLatency,
    Glare,
    LaserPowerDrop,
    Misalignment,
    Occlusion,
    Scenario,
    paper_scenario,
)

FAST = dict(resolution=640, sensing="fast")
IMAGE = dict(resolution=640, sensing="image")


def p_control(obs, gain=3.0):
    return -gain * obs["centre_mm"]


def rollout(env, steps, scenario=None, policy=p_control):
    obs, info = env.reset(seed=0, options={"scenario": scenario} if scenario else None)
    trace = [(obs, info)]
    for _ in range(steps):
        obs, r, term, trunc, info = env.step(policy(obs))
        trace.append((obs, info))
        if term or trunc:
            break
    return trace


def digest(trace) -> str:
    h = hashlib.sha256()
    for obs, info in trace:
        for k in sorted(obs):
            h.update(np.ascontiguousarray(obs[k]).tobytes())
        h.update(repr(sorted(info.items())).encode())
    return h.hexdigest()


def test_make_with_overrides_and_info_truth():
    env = gym.make("PipeAlign-v0", **FAST)
    obs, info = env.reset(seed=0)
    assert info["true_centre_mm"] == (-300.0, -250.0)
    assert obs["centre_mm"] == pytest.approx([-300, -250], abs=1.0)
    assert set(obs) == {"centre_mm", "diameter_mm", "residual_rms_mm", "ring_features", "valid",
                        "age_steps", "previous_command"}
    assert "true_centre_mm" not in obs


def test_make_by_module_path_in_a_fresh_process():
    code = ("import gymnasium as gym; env = gym.make('pipealign:PipeAlign-v0', resolution=640, "
            "sensing='fast'); print(env.reset(seed=0)[1]['true_centre_mm'])")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert "(-300.0, -250.0)" in out.stdout


def test_gymnasium_env_checker():
    from gymnasium.utils.env_checker import check_env
    check_env(PipeAlignEnv(**IMAGE), skip_render_check=False)
    check_env(PipeAlignEnv(**FAST))


def test_stable_baselines3_env_checker():
    from stable_baselines3.common.env_checker import check_env
    check_env(PipeAlignEnv(**FAST), warn=False)


def test_paper_scenario_converges_and_recovers():
    env = PipeAlignEnv(**FAST)
    trace = rollout(env, 1000)
    infos = [i for _, i in trace]
    assert len(trace) == 601 and not infos[-1]["failure"]
    before_step = infos[295]  # 5.9 s, just before the disturbance
    assert before_step["true_error_mm"] < 1.0
    assert infos[305]["true_error_mm"] > 100  # the step hit
    assert infos[-1]["true_error_mm"] < 1.0


def test_same_scenario_and_actions_are_bit_identical_in_one_process():
    a = digest(rollout(PipeAlignEnv(**IMAGE), 12))
    b = digest(rollout(PipeAlignEnv(**IMAGE), 12))
    assert a == b


SUBPROCESS = """
import sys, pickle
sys.path.insert(0, {tests!r})
from test_env import rollout, digest, IMAGE
from pipealign.envs.pipe_align_env import PipeAlignEnv
print(digest(rollout(PipeAlignEnv(**IMAGE), 12)))
"""


def test_bit_identical_across_processes():
    import os
    here = os.path.dirname(__file__)
    out = subprocess.run([sys.executable, "-c", SUBPROCESS.format(tests=here)], capture_output=True,
                         text=True, check=True).stdout.strip()
    assert out == digest(rollout(PipeAlignEnv(**IMAGE), 12))


def test_bit_identical_through_async_vector_env():
    n = 6
    vec = gym.vector.AsyncVectorEnv([lambda: PipeAlignEnv(**FAST)] * 2)
    obs, _ = vec.reset(seed=[0, 0])
    seen = [obs["centre_mm"].copy()]
    for _ in range(n):
        obs, *_ = vec.step(-3.0 * obs["centre_mm"])
        seen.append(obs["centre_mm"].copy())
    vec.close()
    single = [o["centre_mm"] for o, _ in rollout(PipeAlignEnv(**FAST), n)]
    for s, v in zip(single, seen, strict=True):
        np.testing.assert_array_equal(v[0], s)
        np.testing.assert_array_equal(v[1], s)


def test_scenario_does_not_depend_on_the_controller():
    sc = Scenario(id="d", initial_offset_mm=(50, 50),
                  faults=(DroppedFrames(t_s=0.1, duration_s=1.0, probability=0.4, seed=2),))
    lazy = rollout(PipeAlignEnv(**FAST), 60, sc, policy=lambda o: np.zeros(2))
    eager = rollout(PipeAlignEnv(**FAST), 60, sc, policy=lambda o: -5 * o["centre_mm"])
    drops = [[i["frame_reason"] == "dropped frame" for _, i in t] for t in (lazy, eager)]
    assert drops[0] == drops[1] and any(drops[0])


def fault_run(fault, steps=30, **cfg):
    sc = Scenario(id="f", initial_offset_mm=(100, -80), faults=(fault,))
    return rollout(PipeAlignEnv(**{**IMAGE, **cfg}), steps, sc)


def test_dropped_frame_fault():
    trace = fault_run(DroppedFrames(t_s=0.1, duration_s=0.1))
    dropped = [(o, i) for o, i in trace if i["frame_reason"] == "dropped frame"]
    assert len(dropped) == 5
    # The observation lags the frame by one step (the lunette preset's latency).
    later = [o["valid"][0] for o, i in trace[6:12]]
    assert 0 in later


def test_occlusion_and_glare_keep_a_valid_measurement():
    for fault in (Occlusion(arc_deg=(200, 320)), Glare(spots=8)):
        trace = fault_run(fault, steps=5)
        assert all(o["valid"][0] == 1 for o, _ in trace[2:])
        obs, info = trace[-1]
        assert math.dist(obs["centre_mm"], info["true_centre_mm"]) < 15  # one frame of lag


def test_laser_power_drop_to_zero_invalidates():
    trace = fault_run(LaserPowerDrop(t_s=0.0, scale=0.0), steps=4)
    assert all(i["frame_valid"] is False for _, i in trace)
    assert "not found" in trace[-1][1]["frame_reason"]


def test_misalignment_biases_the_measurement():
    trace = fault_run(Misalignment(camera_rotation_deg=(2.0, 0.0, 0.0)), steps=0)
    obs, info = trace[0]
    assert math.dist(obs["centre_mm"], info["true_centre_mm"]) > 10


def test_actuator_stall_freezes_one_axis():
    trace = fault_run(ActuatorStall(t_s=0.0, axis=0), steps=20, sensing="fast")
    x = [i["lunette_mm"][0] for _, i in trace]
    y = [i["lunette_mm"][1] for _, i in trace]
    assert max(x) - min(x) < 0.05 and abs(y[-1] - y[0]) > 5


def test_extra_latency_delays_the_observation():
    base = fault_run(ExtraLatency(t_s=10.0, steps=3), steps=10, sensing="fast")
    late = fault_run(ExtraLatency(t_s=0.0, steps=3), steps=10, sensing="fast",)
    # The lagging run sees the initial pose for three more steps.
    assert late[3][0]["centre_mm"] == pytest.approx(late[0][0]["centre_mm"])
    assert base[3][0]["centre_mm"] != pytest.approx(base[0][0]["centre_mm"])


def test_actions_are_clipped_and_checked():
    env = PipeAlignEnv(**FAST)
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.array([500.0, -20.0]))
    assert info["clipped"] and info["clip_amount_mm_s"] == (400.0, 0.0)
    for bad in (np.array([np.nan, 0.0]), [np.inf, 1.0], [1.0, 2.0, 3.0], "fast", None):
        with pytest.raises(ValueError, match="2 finite speeds"):
            env.step(bad)


def test_ring_lost_terminates():
    sc = Scenario(id="lost", initial_offset_mm=(0, 0), faults=(LaserPowerDrop(t_s=0.0, scale=0.0),))
    trace = rollout(PipeAlignEnv(**FAST, max_lost_steps=5), 50, sc)
    assert len(trace) == 7 and "ring lost" in trace[-1][1]["failure"]


def test_travel_limit_terminates():
    env = PipeAlignEnv(**FAST)
    trace = rollout(env, 400, paper_scenario(15.0), policy=lambda o: np.array([-100.0, 0.0]))
    assert trace[-1][1]["failure"] in ("travel limit hit", "camera reached the pipe's wall")


def test_seed_preset():
    env = PipeAlignEnv(preset="seed", **FAST)
    trace = rollout(env, 200, policy=lambda o: -10.0 * o["centre_mm"])
    assert len(trace) == 101  # 100 steps of 10 ms
    xy = np.array([i["true_centre_mm"] for _, i in trace])
    # Fig. 7's shape: both axes converge monotonically, no overshoot, before and after the step
    # (which the seed's loop makes after the frame at 0.50 s: the frame at 0.51 s shows it), but
    # for the fast sensor's noise once aligned.
    assert np.all(np.diff(np.abs(xy[:51]), axis=0) <= 0.05)
    assert np.all(np.diff(np.abs(xy[51:]), axis=0) <= 0.05)
    assert np.allclose(xy[51], (200, -150), atol=0.1)
    assert trace[50][1]["true_error_mm"] < 0.1 and trace[-1][1]["true_error_mm"] < 0.1


def test_render_rgb_array_has_the_overlay():
    env = PipeAlignEnv(render_mode="rgb_array", **IMAGE)
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (640, 640, 3)
    assert (np.all(frame == (0, 255, 0), axis=2)).sum() > 500


def test_image_observation():
    env = PipeAlignEnv(image_observation=True, image_size=32, **IMAGE)
    obs, _ = env.reset(seed=0)
    assert obs["image"].shape == (32, 32, 3) and obs["image"].dtype == np.uint8
    assert env.observation_space.contains(obs)


@pytest.mark.parametrize("overrides, field", [
    ({"pipe_diameter_mm": -1}, "pipe_diameter_mm"),
    ({"laser_distance_mm": -666}, "laser_distance_mm"),
    ({"laser_distance_mm": 10}, "laser_distance_mm"),  # ring outside the field of view
    ({"resolution": 10}, "resolution"),
    ({"preset": "fast"}, "preset"),
    ({"lunette": {"speed_limit_mm_s": 0}}, "lunette.speed_limit_mm_s"),
    ({"colour": "red"}, "colour"),
])
def test_bad_configs_fail_on_load_naming_the_field(overrides, field):
    with pytest.raises(ValueError, match=field.replace(".", r"\.")):
        load_env_config(**overrides)


def test_config_from_a_yaml_file(tmp_path):
    path = tmp_path / "env.yaml"
    path.write_text("preset: seed\nresolution: 640\nsensing: fast\n")
    env = gym.make("PipeAlign-v0", config=str(path))
    assert env.unwrapped.dt == 0.01
    path.write_text("resolution: -3\n")
    with pytest.raises(ValueError, match="resolution"):
        gym.make("PipeAlign-v0", config=str(path))


def test_pickled_scenario_reset_option():
    sc = Scenario(id="p", initial_offset_mm=(10, 20))
    env = PipeAlignEnv(**FAST)
    _, info = env.reset(options={"scenario": pickle.loads(pickle.dumps(sc))})
    assert info["true_centre_mm"] == (10.0, 20.0)
    _, info = env.reset(options={"scenario": sc.model_dump()})
    assert info["scenario_id"] == "p"
