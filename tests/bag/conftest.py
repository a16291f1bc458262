"""A short recorded platoon run shared by the recording tests (one run per test session)."""

from __future__ import annotations

import pytest

RUN_S = 6.0


@pytest.fixture(scope="session")
def platoon_recording(tmp_path_factory):
    """(bag directory, session report) of ``platoon`` for 6 s, recorded with every topic."""
    from carma.session import Session

    bag = tmp_path_factory.mktemp("rec") / "platoon_bag"
    session = Session("platoon", seed=1, record=str(bag))
    report = session.run(RUN_S)
    return bag, report, session.recording
