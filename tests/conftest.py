"""Shared fixtures: the dev data folder (optional) and a private decomposition cache."""

import os
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DEV = ROOT.parent / "shared" / "data" / "dev"

# The Ray tests start private heads without token authentication.  Ray (2.61) reads
# RAY_AUTH_MODE once, when it is first imported, so the driver's side of that choice must be
# made here, before any test module imports ray; setting it later (monkeypatch) is ignored.
os.environ.setdefault("RAY_AUTH_MODE", "disabled")


@pytest.fixture(autouse=True, scope="session")
def _private_cache(tmp_path_factory):
    # Tests never read or write the user's decomposition cache.
    os.environ["CHAIR_IMAGINATION_CACHE"] = str(tmp_path_factory.mktemp("cache"))
    yield


@pytest.fixture(scope="session")
def dev_data() -> Path:
    """The shared dev set, or a clean skip where it is absent."""
    if not (DEV / "labels.csv").exists():
        pytest.skip(f"dev data not found at {DEV} (../shared/data/dev): skipping tests that need it")
    return DEV
