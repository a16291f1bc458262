"""Shared fixtures."""

import pytest

from carma.core import Context


@pytest.fixture
def sim_ctx():
    ctx = Context.simulated(seed=7)
    yield ctx
    ctx.shutdown()
