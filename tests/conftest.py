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


def assert_run_refused(name: str, sets: list[str], words: str) -> None:
    """`drillsense run NAME --set ...` is refused as the brief asks: exit 2, one line naming
    what is wrong (``words``), no traceback."""
    args = ["run", name, "--no-figure"]
    for s in sets:
        args += ["--set", s]
    r = cli(*args)
    assert r.returncode == 2
    assert words in r.stderr and "Traceback" not in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
