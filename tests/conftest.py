import os
import subprocess
import sys
from pathlib import Path

import pytest

from drillsense import load_scenario, simulate

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="session")
def paper_torque():
    return simulate(load_scenario("paper-torque"))


@pytest.fixture(scope="session")
def paper_friction():
    return simulate(load_scenario("paper-friction"))


def cli(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess:
    """Run the installed command line as a user would."""
    exe = Path(sys.executable).with_name("drillsense")
    env = dict(os.environ, COLUMNS="200")
    return subprocess.run(
        [str(exe), *args], capture_output=True, text=True, cwd=cwd, env=env, timeout=600
    )
