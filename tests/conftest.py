from pathlib import Path

import pytest
from pipealign.envs.camera import OcamCamera

SEED_DIR = Path(__file__).resolve().parents[2] / "shared" / "seed"


@pytest.fixture(scope="session")
def seed_camera() -> OcamCamera:
    return OcamCamera.seed_default()


@pytest.fixture(scope="session")
def camera640() -> OcamCamera:
    return OcamCamera.seed_default(640)


@pytest.fixture(scope="session")
def seed_figures() -> Path:
    path = SEED_DIR / "figures"
    if not path.is_dir():
        pytest.skip("the seed's figures (../shared/seed/figures) are not beside this checkout")
    return path
