"""Fixtures shared by the test modules: thread settings that no test leaks to the next, and
one Ray token for every Ray a test process starts."""

from __future__ import annotations

import os
import sys
from collections.abc import Callable, Iterator
from contextlib import AbstractContextManager, contextmanager

import pytest
from ray_cluster import SESSION_TOKEN

from lsdiff_env.vehicle.threads import ENV_VAR, available_threads

# Ray keeps the first token a process connects with: a local Ray started after a test
# cluster (or before it) must have the same one, or it refuses this process
os.environ["RAY_AUTH_TOKEN"] = SESSION_TOKEN


@contextmanager
def _thread_settings_kept() -> Iterator[None]:
    """Put ``LSDIFF_NUM_THREADS`` and torch's thread count back on exit: an in-process
    training run sets both (``agents.training.configure_threads``)."""
    saved_env = os.environ.get(ENV_VAR)
    torch = sys.modules.get("torch")
    saved_torch = torch.get_num_threads() if torch is not None else None
    try:
        yield
    finally:
        if saved_env is None:
            os.environ.pop(ENV_VAR, None)
        else:
            os.environ[ENV_VAR] = saved_env
        torch = sys.modules.get("torch")
        if torch is not None:
            torch.set_num_threads(saved_torch or os.cpu_count() or 1)


@pytest.fixture(autouse=True)
def _restore_thread_settings() -> Iterator[None]:
    """No test leaks its thread settings to the next."""
    with _thread_settings_kept():
        yield


@pytest.fixture(scope="session")
def thread_settings_kept() -> Callable[[], AbstractContextManager[None]]:
    """The context manager that puts the thread settings back, for fixtures wider than one
    test (a module-scoped training run is set up before the autouse fixture above saves
    the settings, so only this can undo what it sets)."""
    return _thread_settings_kept


@pytest.fixture
def parallel_kernels(monkeypatch: pytest.MonkeyPatch) -> int:
    """Batches built in the test run their parallel kernels on 2 threads (skipped where
    the process has one core); returns the thread count."""
    if available_threads() < 2:
        pytest.skip("the parallel kernels need 2 cores")
    monkeypatch.setenv(ENV_VAR, "2")
    return 2
