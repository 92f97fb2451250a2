"""Shared settings for the environment tests."""

import pytest

try:  # BLAS threads fight over the cores on the small dense algebra of a 148-panel lattice
    from threadpoolctl import threadpool_limits

    threadpool_limits(1)
except ImportError:  # pragma: no cover
    pass


@pytest.fixture(scope="session", autouse=True)
def _warm():
    from morphgym.warmup import ensure_compiled

    ensure_compiled()
