"""Shared fixtures: a private network cache, and paper-scene runs reused across tests."""

from __future__ import annotations

import os
from pathlib import Path

import pytest


@pytest.fixture(scope="session", autouse=True)
def _private_cache(tmp_path_factory: pytest.TempPathFactory) -> Path:
    # Built networks go to a per-session folder (also for CLI subprocesses, which inherit it).
    cache = tmp_path_factory.mktemp("v2v-cache")
    os.environ["V2V_SIM_CACHE"] = str(cache)
    return cache
