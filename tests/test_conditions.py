"""Conditions drawn per scenario (the suite's tasks, PPO's training), the true plant's deviation,
and the tracking score."""

import math

import numpy as np
import pytest

from pipealign.benchmarks.analysis.episodes import tracking_references, tracking_score
from pipealign.benchmarks.running.runner import oracle_bounds
from pipealign.benchmarks.spec.config import BenchConfig
from pipealign.benchmarks.spec.scenarios import variant_scenarios
from pipealign.envs.rig import LunetteConfig
from pipealign.envs.world.conditions import (
    Conditions,
    TrainingRandomisation,
    apply_conditions,
    training_scenario,
)
from pipealign.envs.world.scenario import (
    PlantDeviation,
    Randomisation,
    Scenario,
    random_scenarios,
    randomised_scenario,
)
from pipealign.envs.world.world import World

BASE = random_scenarios(8, 3, 12.0).scenarios


def test_draws_are_pure_functions_of_seed_and_index_within_their_ranges():
    cond = Conditions(seed=4, tau_scale=(0.5, 3.0), motor_gain=(0.85, 1.15),
                      command_delay_steps=(0, 2), occlusion_deg=(10.0, 180.0),
                      offset_radius_mm=(380.0, 430.0))
    a = [apply_conditions(cond, sc, [i], 12.0) for i, sc in enumerate(BASE)]
    assert a == [apply_conditions(cond, sc, [i], 12.0) for i, sc in enumerate(BASE)]
    for sc in a:
        assert 0.5 <= sc.plant.tau_scale <= 3.0 and 0.85 <= sc.plant.motor_gain <= 1.15
        assert sc.plant.extra_command_delay_steps in (0, 1, 2)
        assert 380 <= math.hypot(*sc.initial_offset_mm) <= 430
        (occ,) = sc.faults
        assert 10 <= (occ.arc_deg[1] - occ.arc_deg[0]) % 360 <= 180
    assert len({s.plant.tau_scale for s in a}) == len(a)  # scenarios differ
    # Setting one more range changes no other draw.
    b = apply_conditions(cond.model_copy(update={"backlash_mm": (0.5, 2.0)}), BASE[0], [0], 12.0)
    assert b.plant.tau_scale == a[0].plant.tau_scale and b.initial_offset_mm == a[0].initial_offset_mm
    # Another seed, other draws.
    assert apply_conditions(cond.model_copy(update={"seed": 5}), BASE[0], [0], 12.0) != a[0]


def test_vibration_and_ramp_replace_the_step():
    vib = apply_conditions(Conditions(vibration_hz=(1.0, 1.0), vibration_mm=(5.0, 5.0)), BASE[0], [0], 12.0)
    assert [d.kind for d in vib.disturbances] == ["vibration"]
    assert math.hypot(*vib.disturbances[0].amplitude_mm) == pytest.approx(5.0)
    ramp = apply_conditions(Conditions(ramp_mm_s=(10.0, 10.0)), BASE[0], [0], 12.0)
    assert np.linalg.norm(ramp.disturbance_mm(2.0) - ramp.disturbance_mm(1.0)) == pytest.approx(10.0)
    assert ramp.segment_starts_s(12.0) == [0.0]


@pytest.mark.parametrize("bad, field", [
    ({"tau_scale": (2.0, 1.0)}, "tau_scale"),
    ({"vibration_hz": (1.0, 2.0)}, "vibration_hz"),
    ({"occlusion_deg": (0.0, 400.0)}, "occlusion_deg"),
    ({"laser_power": (0.5, 1.5)}, "laser_power"),
    ({"motor_gain": (0.0, 1.0)}, "motor_gain"),
])
def test_bad_conditions_name_the_field(bad, field):
    with pytest.raises(ValueError, match=field):
        Conditions(**bad)


def _run(plant, command, steps=40):
    world = World(LunetteConfig(speed_noise_mm_s=0.0), 0.02, 1000.0, 300.0, camera=None)
    world.reset(Scenario(id="s", initial_offset_mm=(0.0, 0.0), plant=plant))
    for _ in range(steps):
        world.step(np.asarray(command, float))
    return world.lunette


def test_true_plant_deviation_moves_the_pipe_as_its_parameters_say():
    nominal = _run(None, (50.0, 0.0))
    gained = _run(PlantDeviation(motor_gain=1.1), (50.0, 0.0))
    assert gained.speed[0] == pytest.approx(1.1 * nominal.speed[0])
    slow = _run(PlantDeviation(speed_limit_scale=0.8), (100.0, 0.0))
    assert slow.speed[0] == pytest.approx(80.0)
    lag = _run(PlantDeviation(tau_scale=3.0), (50.0, 0.0), steps=5)
    assert lag.config.tau_s == pytest.approx(0.15) and lag.speed[0] < _run(None, (50.0, 0.0), 5).speed[0]
    stuck = _run(PlantDeviation(stiction_mm_s=3.0), (2.0, 5.0))
    assert stuck.position[0] == 0.0 and stuck.position[1] > 0.0  # 2 mm/s never breaks away
    delayed = _run(PlantDeviation(extra_command_delay_steps=2), (50.0, 0.0), steps=2)
    assert delayed.position[0] == 0.0


def test_stiction_acts_when_a_delayed_command_reaches_a_resting_axis():
    # An ideal speed loop (tau 0) and 2 steps of command delay: a 50 mm/s pulse, then 2 mm/s
    # commands, the first issued while the pulse still moves the axis. By the time it arrives
    # the axis is at rest, and 2 mm/s never breaks the 3 mm/s of static friction.
    world = World(LunetteConfig(tau_s=0.0, accel_limit_mm_s2=None, speed_noise_mm_s=0.0), 0.02,
                  1000.0, 300.0, camera=None)
    plant = PlantDeviation(stiction_mm_s=3.0, extra_command_delay_steps=2)
    world.reset(Scenario(id="s", initial_offset_mm=(0.0, 0.0), plant=plant))
    for u in (50.0, 0.0, 0.0) + (2.0,) * 10:
        world.step(np.array([u, 0.0]))
    assert world.lunette.position[0] == pytest.approx(50.0 * 0.02)  # the pulse's step only
    assert world.lunette.speed[0] == 0.0


def test_time_optimal_bound_uses_the_true_plant():
    doc = {"name": "t", "env": {"sensing": "fast", "resolution": 640},
           "scenarios": {"kind": "random", "n": 3, "master_seed": 9},
           "controllers": [{"name": "pid_pbvs"}],
           "variants": [{"label": "nominal"},
                        {"label": "slow", "conditions": {"speed_limit_scale": [0.8, 0.8]}},
                        {"label": "weak", "conditions": {"motor_gain": [0.5, 0.5]}}]}
    cfg = BenchConfig.model_validate(doc)
    b = oracle_bounds(cfg)
    for sc in variant_scenarios(cfg, cfg.variants[0]):
        nominal, slow, weak = (b[(v, sc.id)][0] for v in ("nominal", "slow", "weak"))
        assert slow > nominal and weak > slow  # 80 mm/s, then at most 50 mm/s reached


def test_tracking_score_and_its_reference():
    assert tracking_score(0.0, 2.0) == 1.0 and tracking_score(1.0, 2.0) == 0.5
    assert tracking_score(3.0, 2.0) == 0.0 and tracking_score(math.inf, 2.0) == 0.0
    assert math.isnan(tracking_score(1.0, 0.0))
    doc = {"name": "t", "env": {"sensing": "fast", "resolution": 640},
           "scenarios": {"kind": "random", "n": 2, "master_seed": 9},
           "controllers": [{"name": "pid_pbvs"}],
           "variants": [{"label": "vib", "score": "tracking",
                         "conditions": {"vibration_hz": [1.0, 1.0], "vibration_mm": [4.0, 4.0]}}]}
    ref = tracking_references(BenchConfig.model_validate(doc))
    # A 4 mm sine over 8 whole periods (after the 4 s transient): RMS 4 / sqrt(2).
    assert list(ref.values()) == pytest.approx([4 / math.sqrt(2)] * 2, rel=2e-3)


def test_training_stream_without_conditions_is_the_randomisation():
    spec = TrainingRandomisation()
    assert all(training_scenario(spec, 1, i, 6.0) == randomised_scenario(Randomisation(), 1, i, 6.0)
               for i in range(20))
    spec = TrainingRandomisation(conditions=[Conditions(seed=1, ramp_mm_s=(1.0, 2.0))])
    kinds = {training_scenario(spec, 1, i, 6.0).disturbances[:1] == () or
             training_scenario(spec, 1, i, 6.0).disturbances[0].kind for i in range(40)}
    assert "ramp" in kinds and ("step" in kinds or True in kinds)


def test_noise_scale_is_drawn_in_its_range_and_changes_no_other_draw():
    cond = Conditions(seed=4, tau_scale=(0.5, 3.0))
    noisy = cond.model_copy(update={"noise_scale": (3.0, 6.0)})
    for i, sc in enumerate(BASE):
        a, b = apply_conditions(cond, sc, [i], 12.0), apply_conditions(noisy, sc, [i], 12.0)
        assert a.noise_scale == sc.noise_scale and 3.0 <= b.noise_scale <= 6.0
        assert b.plant == a.plant and b.faults == a.faults


def test_a_tasks_own_band_scores_its_settling_and_bounds_it():
    doc = {"name": "t", "env": {"sensing": "fast", "resolution": 640},
           "scenarios": {"kind": "random", "n": 2, "master_seed": 9},
           "controllers": [{"name": "pid_pbvs"}],
           "variants": [{"label": "nominal"}, {"label": "precision", "band_mm": 0.2}]}
    cfg = BenchConfig.model_validate(doc)
    assert cfg.band_mm("nominal") == 1.0 and cfg.band_mm("precision") == 0.2
    b = oracle_bounds(cfg)
    for sc in variant_scenarios(cfg, cfg.variants[0]):
        assert b[("precision", sc.id)][0] > b[("nominal", sc.id)][0]  # a tighter band takes longer
    # Unset, the field leaves the config's hash as it was before it existed.
    plain = BenchConfig.model_validate({**doc, "variants": [{"label": "nominal"}]})
    assert "band_mm" not in plain.record()["variants"][0]
    with pytest.raises(ValueError, match="band_mm"):
        BenchConfig.model_validate({**doc, "variants": [{"label": "p", "band_mm": 0}]})
