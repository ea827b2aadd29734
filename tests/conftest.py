from __future__ import annotations

import numpy as np
import pytest

from planning.config import JawConfig, RobotConfig, ShearsConfig, TouchConfig
from planning.robot_model import RobotModel

# The shears as two 15 mm-wide slabs 7.5 cm long from a 7 cm-wide motor body (the model before shears.md): tests of
# the collision rules written in its numbers (``jaw a`` is the blade, ``jaw b`` the hook), in strict mode: the jaws
# touch only the organ being cut.
SLAB_JAW = JawConfig(thickness_m=0.006, length_m=0.075, root_width_m=0.015, tip_width_m=0.015)
SLAB_SHEARS = ShearsConfig(pivot_to_tcp_m=0.06, blade=SLAB_JAW, hook=SLAB_JAW, jaw_segments=1, head_length_m=0.0,
                           body_radius_m=0.035, touch=TouchConfig(strict=True))


@pytest.fixture(scope="session")
def robot() -> RobotModel:
    return RobotModel()


@pytest.fixture(scope="session")
def slab_robot() -> RobotModel:
    """The robot with ``SLAB_SHEARS``."""
    return RobotModel(RobotConfig(shears=SLAB_SHEARS))


@pytest.fixture()
def rng() -> np.random.Generator:
    return np.random.default_rng(1234)
