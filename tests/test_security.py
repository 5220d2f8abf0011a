"""The trust model's checks (docs/security.md): a learned model's normalisation is read as plain
arrays, never unpickled; the older pickle is still read, with a warning; the numbers and the
policy's actions are the same in either format; nothing the package reads with numpy unpickles."""

import ast
import io
import pickle
import shutil
import warnings
from pathlib import Path

import numpy as np
import pytest
from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

from pipealign.benchmarks.jobs.training import restored_normalisation
from pipealign.controllers import ppo
from pipealign.controllers.ppo import (
    Normalisation,
    PickleNormalisationWarning,
    convert_normalisation,
    load_policy,
    read_normalisation,
    save_normalisation,
)

ROOT = Path(__file__).resolve().parents[1]


class Touch:
    """A pickle that, when loaded, creates ``marker``: proof that loading ran its code."""

    def __init__(self, marker: Path):
        self.marker = marker

    def __reduce__(self):
        return Path.touch, (self.marker,)


def crafted_pickle(marker: Path) -> bytes:
    return pickle.dumps(Touch(marker))


@pytest.fixture
def warn_again(monkeypatch):
    """A fresh process's state: the pickle warning not yet given."""
    monkeypatch.setattr(ppo, "_pickle_warned", False)
    load_policy.cache_clear()
    yield
    load_policy.cache_clear()


def vec_normalize(norm_obs=True, seed=0):
    import gymnasium as gym

    venv = VecNormalize(DummyVecEnv([lambda: gym.make("Pendulum-v1")]), norm_obs=norm_obs,
                        norm_reward=True, gamma=0.97, clip_obs=5.0)
    rng = np.random.default_rng(seed)
    if norm_obs:
        venv.obs_rms.mean, venv.obs_rms.var = rng.normal(size=3), rng.random(3) + 0.1
        venv.obs_rms.count = 123.0
    venv.ret_rms.mean, venv.ret_rms.var, venv.ret_rms.count = np.float64(-4.5), np.float64(7.25), 99.0
    return venv


def test_a_crafted_pickle_at_the_new_formats_path_is_refused_not_run(tmp_path):
    marker = tmp_path / "ran"
    path = tmp_path / "vecnormalize.npz"
    path.write_bytes(crafted_pickle(marker))
    with pytest.raises(ValueError, match="not a normalisation file"):
        read_normalisation(path)
    # an npz holding an object array (a pickle inside a .npy member)
    buf = io.BytesIO()
    np.savez(buf, obs_mean=np.array([Touch(marker)], dtype=object))
    path.write_bytes(buf.getvalue())
    with pytest.raises(ValueError, match="not a normalisation file"):
        read_normalisation(path)
    assert not marker.exists()


def test_a_model_folder_with_both_formats_reads_the_arrays_and_never_the_pickle(tmp_path, warn_again):
    marker = tmp_path / "ran"
    folder = tmp_path / "seed0"
    shutil.copytree(ROOT / "results/models/ppo/seed0", folder)
    convert_normalisation(folder)
    (folder / "vecnormalize.pkl").write_bytes(crafted_pickle(marker))
    with warnings.catch_warnings():
        warnings.simplefilter("error", PickleNormalisationWarning)
        load_policy(folder, "ppo")
    assert not marker.exists()


def test_the_older_pickle_is_read_with_a_warning_once_a_process(tmp_path, warn_again):
    venv = vec_normalize()
    for name in ("a", "b"):
        (tmp_path / name).mkdir()
        venv.save(str(tmp_path / name / "vecnormalize.pkl"))
    with pytest.warns(PickleNormalisationWarning) as seen:
        read_normalisation(tmp_path / "a" / "vecnormalize.pkl")
    message = str(seen[0].message)
    assert str(tmp_path / "a" / "vecnormalize.pkl") in message and "runs whatever code" in message
    assert "convert_normalisation" in message
    with warnings.catch_warnings():
        warnings.simplefilter("error", PickleNormalisationWarning)
        read_normalisation(tmp_path / "b" / "vecnormalize.pkl")  # once a process, not once a file


def test_the_arrays_hold_the_very_numbers_of_the_pickle(tmp_path, warn_again):
    venv = vec_normalize()
    venv.save(str(tmp_path / "vecnormalize.pkl"))
    written = convert_normalisation(tmp_path)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PickleNormalisationWarning)
        old = read_normalisation(tmp_path / "vecnormalize.pkl")
    new = read_normalisation(written)
    for k, v in vars(old).items():
        assert np.array_equal(getattr(new, k), v), k
    x = np.random.default_rng(1).normal(size=(50, 3)) * 4
    # SB3's own arithmetic (the controller, like SB3, hands the network float32)
    assert np.array_equal(new.normaliser()(x).astype(np.float32), venv.normalize_obs(x))
    # what a resumed training gets back: the same as SB3's own load of the pickle
    import gymnasium as gym

    def env():
        return DummyVecEnv([lambda: gym.make("Pendulum-v1")])

    ours = restored_normalisation(new, env())
    sb3s = VecNormalize.load(str(tmp_path / "vecnormalize.pkl"), env())
    assert vars(Normalisation.of(ours)).keys() == vars(old).keys()
    for k, v in vars(Normalisation.of(sb3s)).items():
        assert np.array_equal(getattr(Normalisation.of(ours), k), v), k


def test_the_checkouts_own_models_are_read_without_the_warning_and_a_copy_is_not(tmp_path,
                                                                                warn_again):
    shipped = ppo._REPO / "results/models/ppo/seed0/vecnormalize.pkl"
    with warnings.catch_warnings():
        warnings.simplefilter("error", PickleNormalisationWarning)
        read_normalisation(shipped)  # committed beside the code: trusted as the code is
    (tmp_path / "vecnormalize.pkl").write_bytes(shipped.read_bytes())
    with pytest.warns(PickleNormalisationWarning):
        read_normalisation(tmp_path / "vecnormalize.pkl")


@pytest.mark.parametrize("models", ["ppo_suite", "sac_suite_tuned", "recurrent_ppo_suite"])
def test_a_committed_policys_actions_are_bit_identical_after_conversion(tmp_path, warn_again, models):
    from pipealign.controllers import make_controller
    from pipealign.envs.pipe_align_env import PipeAlignEnv

    algorithm = {"ppo_suite": "ppo", "sac_suite_tuned": "sac", "recurrent_ppo_suite": "recurrent_ppo"}[models]
    old, new = tmp_path / "old" / "seed0", tmp_path / "new" / "seed0"
    shutil.copytree(ROOT / "results/models" / models / "seed0", old)
    shutil.copytree(old, new)
    convert_normalisation(new)
    (new / "vecnormalize.pkl").unlink()
    rng = np.random.default_rng(7)
    observations = [{"centre_mm": rng.normal(0, 150, 2), "previous_command": rng.uniform(-100, 100, 2),
                     "valid": np.array([int(rng.random() > 0.1)]),
                     "age_steps": np.array([float(rng.integers(0, 4))])} for _ in range(40)]
    actions = {}
    rig = PipeAlignEnv(resolution=640, sensing="fast").rig_model()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PickleNormalisationWarning)
        for tag, folder in (("old", old), ("new", new)):
            ctl = make_controller(algorithm, rig, {"models_dir": str(folder.parent)})
            ctl.reset()
            actions[tag] = np.array([ctl.act(o) for o in observations])
    assert np.array_equal(actions["old"], actions["new"])


def test_a_broken_or_foreign_npz_names_what_is_wrong(tmp_path):
    good = Normalisation.of(vec_normalize()).arrays()
    for drop, change, words in (("gamma", {}, "no field 'gamma'"),
                                (None, {"obs_var": np.array([1.0, -1.0, 1.0])}, "negative variance"),
                                (None, {"obs_mean": np.array([np.nan, 0, 0])}, "'obs_mean' is not finite"),
                                (None, {"norm_obs": np.array([1, 2])}, "'norm_obs' is not a flag")):
        fields = {k: v for k, v in good.items() if k != drop} | change
        save_normalisation(Normalisation.of(vec_normalize()), tmp_path / "vecnormalize.npz")
        buf = io.BytesIO()
        np.savez(buf, **fields)
        (tmp_path / "vecnormalize.npz").write_bytes(buf.getvalue())
        with pytest.raises(ValueError, match=words):
            read_normalisation(tmp_path / "vecnormalize.npz")


def test_a_model_folder_without_normalisation_names_both_files(tmp_path):
    (tmp_path / "model.zip").write_bytes(b"")
    with pytest.raises(ValueError, match=r"vecnormalize\.npz \(or the older vecnormalize\.pkl\) not found"):
        ppo.check_model_dir(tmp_path)


def test_every_numpy_load_in_the_package_refuses_pickles():
    """docs/security.md says the store, the results and the models' arrays are read without
    pickle: every ``np.load`` of the package passes ``allow_pickle=False``."""
    bad = []
    for d in ("envs", "controllers", "benchmarks", "pipealign"):
        for path in (ROOT / d).rglob("*.py"):
            for node in ast.walk(ast.parse(path.read_text())):
                if (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute)
                        and node.func.attr == "load" and getattr(node.func.value, "id", "") == "np"):
                    ok = any(k.arg == "allow_pickle" and getattr(k.value, "value", True) is False
                             for k in node.keywords)
                    if not ok:
                        bad.append(f"{path.relative_to(ROOT)}:{node.lineno}")
    assert not bad, "np.load without allow_pickle=False: " + ", ".join(bad)
