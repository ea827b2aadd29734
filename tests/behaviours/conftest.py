from __future__ import annotations

import pytest

from tests.behaviours.leaf_helpers import fake_mission


@pytest.fixture()
def make_fake():
    """Small missions on the fake: ``make_fake(faults=None, rules=None, **mission) -> (runner, sim)``; every one's
    event log is closed when the test ends."""
    logs = []

    def make(faults: list[str] | None = None, rules=None, **mission):
        runner, sim, log = fake_mission(faults, rules, **mission)
        logs.append(log)
        return runner, sim

    yield make
    for log in logs:
        log.close()
