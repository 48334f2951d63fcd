"""Shared fixtures: the repository, the `xtask` binary built from it, and a scratch
directory. The tests run the Rust commands and the Python package on the same files
and compare the results."""

import json
import os
import signal
import subprocess
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[3]


@pytest.fixture(scope="session")
def repo() -> Path:
    return REPO


@pytest.fixture
def ctrl_c():
    """Python's own Ctrl-C handler for one test, whatever the process inherited. A process
    started in the background by a non-interactive shell (`cmd &` in a script) inherits
    SIGINT ignored, and Python then installs no handler: a simulated Ctrl-C
    (`_thread.interrupt_main`, `signal.raise_signal`) would do nothing. The previous
    handler is restored afterwards."""
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, previous)


@pytest.fixture(scope="session")
def xtask() -> Path:
    """The `xtask` binary (release), built if needed; GYROWHEEL_XTASK overrides."""
    given = os.environ.get("GYROWHEEL_XTASK")
    if given:
        return Path(given)
    meta = subprocess.run(
        ["cargo", "metadata", "--no-deps", "--format-version", "1"],
        cwd=REPO, check=True, capture_output=True, text=True,
    )
    target = Path(json.loads(meta.stdout)["target_directory"])
    subprocess.run(
        ["cargo", "build", "--release", "--quiet", "--package", "xtask", "--bin", "xtask"],
        cwd=REPO, check=True,
    )
    return target / "release" / "xtask"


@pytest.fixture(scope="session")
def run_xtask(xtask):
    """Runs `xtask ARGS…` in the repository; returns the completed process."""

    def run(*args, ok=True):
        p = subprocess.run(
            [str(xtask), *map(str, args)], cwd=REPO, capture_output=True, text=True
        )
        if ok and p.returncode != 0:
            raise AssertionError(f"xtask {' '.join(map(str, args))} failed:\n{p.stderr}")
        return p

    return run


@pytest.fixture(scope="session")
def scratch(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("gyrowheel")
