"""Set-up for the starcal module's tests: a private pattern-database cache shared by the module and
the starcal binary it is compared with, and the binary itself.

ctest sets PYTHONPATH (the module in build/python), STARCAL_BINARY and STARCAL_REAL_FRAMES_DIR
(tests/python/ctest.cmake). By hand, from the repository:

    PYTHONPATH=build/python python3 -m pytest -q tests/python
"""
import os
import pathlib
import shutil
import tempfile

import pytest

REPOSITORY = pathlib.Path(__file__).resolve().parents[2]


def pytest_configure(config):
    # Set before any test runs: the module reads the cache folder when a camera first identifies,
    # the binary when it starts. Both then build each pattern database once, and the user's own
    # cache is neither read nor written.
    cache = tempfile.mkdtemp(prefix="starcal-python-tests-cache-")
    config.starcal_cache_dir = cache
    os.environ["STARCAL_CACHE_DIR"] = cache


def pytest_unconfigure(config):
    cache = getattr(config, "starcal_cache_dir", None)
    if cache:
        shutil.rmtree(cache, ignore_errors=True)


@pytest.fixture(scope="session")
def starcal_binary():
    """The starcal command line the module must agree with."""
    path = os.environ.get("STARCAL_BINARY") or str(REPOSITORY / "build" / "starcal")
    assert os.access(path, os.X_OK), f"no starcal binary at {path}: build it, or set STARCAL_BINARY"
    return path
