import json

import numpy as np
import pytest

from pipealign.envs.world.scenario import (
    DroppedFrames,
    Misalignment,
    Ramp,
    RandomWalk,
    Scenario,
    ScenarioSet,
    Step,
    Vibration,
    paper_scenario,
    random_scenarios,
)


def test_paper_scenario():
    sc = paper_scenario(15.0)
    assert sc.initial_offset_mm == (-300.0, -250.0)
    np.testing.assert_array_equal(sc.disturbance_mm(7.4), [0, 0])
    np.testing.assert_array_equal(sc.disturbance_mm(7.5), [200, -150])


def test_disturbance_kinds():
    assert Ramp(t_s=1, duration_s=2, delta_mm=(10, -4)).offset(2.0).tolist() == [5, -2]
    v = Vibration(amplitude_mm=(2, 0), frequency_hz=5, t_s=0)
    assert v.offset(0.05)[0] == pytest.approx(2.0)
    walk = RandomWalk(sigma_mm_per_sqrt_s=1.0, seed=3)
    np.testing.assert_array_equal(walk.offset(2.345), walk.offset(2.345))
    samples = np.array([RandomWalk(sigma_mm_per_sqrt_s=1.0, seed=s).offset(4.0) for s in range(300)])
    assert samples.std() == pytest.approx(2.0, rel=0.15)  # sigma sqrt(t)


def test_manifest_round_trip_and_hash(tmp_path):
    sset = random_scenarios(12, master_seed=7, horizon_s=15.0)
    path = tmp_path / "scenarios.json"
    sset.save(path)
    back = ScenarioSet.load(path)
    assert back == sset and back.content_hash == sset.content_hash
    doc = json.loads(path.read_text())
    doc["scenarios"][3]["initial_offset_mm"][0] += 1.0
    path.write_text(json.dumps(doc))
    with pytest.raises(ValueError, match="content hash mismatch"):
        ScenarioSet.load(path)


def test_generation_is_seeded_and_prefix_stable():
    a = random_scenarios(10, master_seed=1, horizon_s=10.0)
    b = random_scenarios(4, master_seed=1, horizon_s=10.0)
    assert a.scenarios[:4] == b.scenarios
    c = random_scenarios(4, master_seed=2, horizon_s=10.0)
    assert c.scenarios != b.scenarios
    radii = [np.hypot(*s.initial_offset_mm) for s in a.scenarios]
    assert max(radii) <= 300.0
    assert len({s.noise_seed for s in a.scenarios}) == 10


def test_scenarios_with_faults_round_trip(tmp_path):
    sc = Scenario(id="f", initial_offset_mm=(1, 2),
                  disturbances=(Step(t_s=1, delta_mm=(3, 4)),),
                  faults=(DroppedFrames(t_s=1, duration_s=2, probability=0.5, seed=4),
                          Misalignment(camera_rotation_deg=(1, 0, 0))))
    sset = ScenarioSet(name="x", scenarios=(sc,))
    sset.save(tmp_path / "s.json")
    assert ScenarioSet.load(tmp_path / "s.json").scenarios[0] == sc


def test_dropped_frames_depend_on_the_frame_only():
    f = DroppedFrames(t_s=0, probability=0.3, seed=9)
    first = [f.dropped(k, 0.1) for k in range(200)]
    again = [f.dropped(k, 0.1) for k in reversed(range(200))][::-1]
    assert first == again and 30 < sum(first) < 90


def test_bad_scenarios_name_the_field():
    with pytest.raises(ValueError, match="probability"):
        DroppedFrames(probability=2.0)
    with pytest.raises(ValueError, match="misalignment"):
        Scenario(id="x", initial_offset_mm=(0, 0),
                 faults=(Misalignment(), Misalignment(laser_pitch_deg=1)))
    with pytest.raises(ValueError, match="kind"):
        Scenario.model_validate({"id": "x", "initial_offset_mm": [0, 0],
                                 "disturbances": [{"kind": "earthquake"}]})
