import os

import numpy as np
import pytest

os.environ.setdefault("MUJOCO_GL", "egl")


@pytest.fixture
def rng():
    return np.random.default_rng(1234)


@pytest.fixture(autouse=True)
def _isolated_cache(tmp_path_factory, monkeypatch):
    # the identified-model cache is per test session, not the user's home
    monkeypatch.setenv("TWIN_CACHE", str(tmp_path_factory.getbasetemp() / "cache"))
