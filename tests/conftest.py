"""Shared test set-up: no test writes to the user's own cache folder."""

import pytest


@pytest.fixture(autouse=True, scope="session")
def _private_cache(tmp_path_factory):
    patch = pytest.MonkeyPatch()
    patch.setenv("PROLEG_CACHE_DIR", str(tmp_path_factory.mktemp("proleg-cache")))
    yield
    patch.undo()
