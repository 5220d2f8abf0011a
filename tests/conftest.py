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
