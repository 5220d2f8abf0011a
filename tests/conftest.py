from pathlib import Path

import pytest

from pipealign.envs.sensing.camera import OcamCamera


@pytest.fixture(scope="session")
def seed_camera() -> OcamCamera:
    return OcamCamera.seed_default()


@pytest.fixture(scope="session")
def camera640() -> OcamCamera:
    return OcamCamera.seed_default(640)


@pytest.fixture(scope="session")
def seed_figures() -> Path:
    """The seed's Unity snapshots that the tests use, shipped in tests/data (see docs/seed.md)."""
    path = Path(__file__).parent / "data"
    assert path.is_dir(), f"{path} is missing: the seed's snapshots should ship with the tests"
    return path


TINY_SUITE = """
name: tinysuite
env: {preset: lunette, resolution: 640, sensing: fast, horizon_steps: 200}
scenarios: {kind: random, n: 2, master_seed: 41, radius_mm: 80, step_radius_mm: 40}
controllers:
  - {name: pid_pbvs}
  - {name: mpc}
variants:
  - {label: nominal}
  - {label: laggy, conditions: {seed: 2, latency_steps: [1, 2]}}
run: {workers: 1, baseline: pid_pbvs, report: suite, bootstrap_samples: 200}
"""


@pytest.fixture(scope="session")
def tiny_suite(tmp_path_factory) -> Path:
    """A two-task suite of two scenarios benched once per session: ``tinysuite.yaml``, its
    committed folder ``committed/`` and its episode store ``store/`` (read them; write an
    entry's folder beside them)."""
    from pipealign.cli import main

    root = tmp_path_factory.mktemp("tinysuite")
    (root / "tinysuite.yaml").write_text(TINY_SUITE)
    assert main(["bench", str(root / "tinysuite.yaml"), "--out", str(root / "committed"),
                 "--store", str(root / "store"), "--no-progress"]) == 0
    return root
