from __future__ import annotations

import numpy as np
import pytest

from planning.robot_model import RobotModel


@pytest.fixture(scope="session")
def robot() -> RobotModel:
    return RobotModel()


@pytest.fixture()
def rng() -> np.random.Generator:
    return np.random.default_rng(1234)
