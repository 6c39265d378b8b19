"""Every input answered (issue 10): one test per class of fault, through the command line
where the promise is the command line's."""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import drillsense
from drillsense import ScenarioError, load_scenario, simulate

from .conftest import cli

SHORT = ["--set", "sim.t_end=0.05", "--set", "tissue.t=[]", "--set", "tissue.kind=[]"]


def one_line_refusal(r: subprocess.CompletedProcess, *words: str) -> str:
    assert r.returncode == 2, (r.returncode, r.stderr)
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in r.stderr, r.stderr
    for w in words:
        assert w in lines[0], lines[0]
    return lines[0]


# 1. text that reaches the console is text
def test_markup_in_names_values_and_paths_is_printed_as_it_is(tmp_path):
    text = load_scenario("paper-torque")
    bad = tmp_path / "m.toml"
    shown = cli("show", "paper-torque").stdout.replace(
        'name = "paper-torque"', 'name = "[bold]x[/x]"'
    )
    bad.write_text(shown)
    out = tmp_path / "[red]o[/y]"
    r = cli("run", str(bad), "--no-figure", "--out", str(out), *SHORT)
    assert r.returncode == 0, r.stderr
    assert "[/y]" in r.stdout and (out / "scenario.toml").exists()
    assert load_scenario(str(out / "scenario.toml")).name == "[bold]x[/x]"
    one_line_refusal(cli("run", "paper-torque", "--set", "motor.RR=1"), "[motor]", "RR")
    one_line_refusal(cli("run", "paper-torque", "--set", "motor.R=[/x]"), "[/x]")
    assert text.name == "paper-torque"


def test_control_characters_in_a_name_are_refused(tmp_path):
    bad = tmp_path / "c.toml"
    bad.write_text(cli("show", "paper-torque").stdout.replace(
        'name = "paper-torque"', 'name = "a\\u0007b\\nc"'))  # fmt: skip
    one_line_refusal(cli("run", str(bad), "--no-figure", "--out", str(tmp_path / "o")), "name")


# 2. physics at the edges: refused or right
@pytest.mark.parametrize(
    "sets, words",
    [
        (["drive.speed_ref_rpm=1e6"], ("speed_ref_rpm", "v_dc/k_e")),
        (["drive.mode=voltage", "drive.v_open=500"], ("v_open", "bus")),
        (["load.value=[-50, -50, -50, -50, -50, -50, -50, -50, -50]", "sim.t_end=0.5"],
         ("step's range", "beyond the bus's drive.v_dc")),
        # checked every step: a log coarser than the run does not hide it
        (["motor.poles=196", "sim.log_dt=0.5"], ("step's range", "98 pole pairs")),
    ],
)  # fmt: skip
def test_settings_no_drive_can_follow_are_refused(sets, words, tmp_path):
    args = ["run", "paper-torque", "--no-figure", "--out", str(tmp_path / "o")]
    for s in sets:
        args += ["--set", s]
    one_line_refusal(cli(*args), *words)
    assert not (tmp_path / "o").exists()


def test_standstill_and_an_absurd_inductance_run_with_a_closed_balance():
    for sets in (["drive.speed_ref_rpm=0", "sim.start=rest"], ["motor.L=1e300"]):
        res = simulate(load_scenario("paper-torque", sets + ["sim.t_end=0.2", "tissue.t=[]",
                                                             "tissue.kind=[]"]))  # fmt: skip
        assert np.isfinite(res.energy_residual()) and abs(res.energy_residual()) < 1e-3


def test_reverse_rotation_and_regeneration_close_the_energy_balance():
    reverse = simulate(load_scenario("paper-torque", ["drive.speed_ref_rpm=-1000"]))
    assert reverse.omega[-1] < 0 and abs(reverse.energy_residual()) < 2e-4
    # a load that drives the motor: the speed loop brakes and the bus takes energy back
    regen = simulate(load_scenario("paper-torque", ["load.t=[0]", "load.value=[-1.0]",
                                                    "tissue.t=[]", "tissue.kind=[]",
                                                    "sim.t_end=1"]))  # fmt: skip
    assert regen.energy["electrical_in_J"] < 0
    assert abs(regen.energy_residual()) < 2e-4


@pytest.mark.parametrize(
    "sets",
    [
        ["drive.speed_ref_rpm=-1000", "sim.t_end=0.5"],  # reverse
        ["load.value=[-12.0]", "sim.t_end=0.3"],  # driven to an EMF above the bus: diodes clamp
        ["drive.mode=voltage", "drive.v_open=-120", "sim.start=rest", "sim.t_end=0.5"],
        ['drive.pwm="switching"', "sim.dt=2.5e-6", "sim.t_end=0.2"],
    ],
)
def test_the_inverter_never_applies_more_than_its_bus(sets):
    # between two terminals the voltage is bounded by the rails whatever the EMF
    base = ["load.t=[0]", "load.value=[0.0]", "tissue.t=[]", "tissue.kind=[]"]
    res = simulate(load_scenario("paper-torque", base + sets))
    v = [res["v_a"], res["v_b"], res["v_c"]]
    line = max(np.abs(v[0] - v[1]).max(), np.abs(v[1] - v[2]).max(), np.abs(v[2] - v[0]).max())
    assert line <= res.scenario.drive.v_dc * (1 + 1e-9)
    assert abs(res.energy_residual()) < 3e-4


# 3. observer and detector settings that cannot work
@pytest.mark.parametrize(
    "sets, words",
    [
        (["observer.kind=dob", "observer.cutoff_hz=1e9"], ("resolves", "2000 Hz")),
        (["observer.kind=eso", "observer.bandwidth_hz=5e4"], ("resolves",)),
        # found by a review: the nominal model or the encoder, the cause, went unnamed
        (["observer.B_nominal=10"], ("resolves", "observer.B_nominal=10", "or observer.B_nominal")),
        (
            ["observer.kind=kalman", "sensors.encoder_counts=1073741824"],
            ("resolves", "sensors.encoder_counts=1073741824"),
        ),
        (["motor.B=10"], ("resolves", "B_nominal=10 (motor.B)")),
        (["tissue.t=[3, 1, 2, 4]"], ("tissue.t", "non-decreasing")),
        (["sim.seed=9007199254740993"], ("sim.seed", "2**53")),
        (["sensors.current_adc_bits=1024"], ("current_adc_bits",)),
        (["detector.canal_drift=1.5"], ("detector.canal_drift", "1.5", "[0.01, 0.99]")),
        # found by test_sweep: the bone's field spanned feed.start_mm even with no feed (6.5 km
        # of 20 um samples, 7 GiB) and was allocated before this was refused; it is no longer
        # built with no feed, and the path keeps its bound so the file stays valid with a feed
        (["feed.start_mm=-6568016"], ("feed.start_mm", "1000 mm")),
    ],
)
def test_observer_and_detector_settings_that_cannot_work_are_refused(sets, words):
    args = ["run", "paper-torque", "--no-figure"]
    for s in sets:
        args += ["--set", s]
    one_line_refusal(cli(*args), *words)


def test_a_detector_at_its_event_limit_says_so(tmp_path):
    r = cli("run", "paper-torque", "--no-figure", "--out", str(tmp_path), "--set",
            "detector.kind=level", "--set", "detector.threshold=1e-9", "--set",
            "detector.hold_s=0", "--set", "sim.t_end=1")  # fmt: skip
    assert r.returncode == 0 and "warning: the detector hit its limit" in r.stderr
    import json

    m = json.loads((tmp_path / "metrics.json").read_text())
    assert m["detection"]["events_not_kept"] > 0 and m["warnings"]


def test_accepted_settings_never_crash_the_metrics():
    for sets in (["sensors.encoder_counts=3"], ["observer.kind=eso", "observer.bandwidth_hz=0.5"],
                 ["observer.kind=kalman", "observer.process_noise=1e-7",
                  "sensors.current_noise_std=0.1"]):  # fmt: skip
        res = simulate(load_scenario("paper-torque", sets + ["sim.t_end=2.5"]))
        assert "summary" in res.metrics


# 4. size before work
def test_a_log_larger_than_memory_is_refused_before_anything_is_allocated():
    t0 = time.perf_counter()
    r = cli("run", "paper-torque", "--set", "sim.log_dt=5e-5", "--set", "sim.t_end=1e6")
    one_line_refusal(r, "GiB", "sim.log_dt", "sim.t_end")
    assert time.perf_counter() - t0 < 30


# 5. output faults before the run, atomic files, interrupts
def test_output_faults_are_refused_before_the_run(tmp_path):
    a_file = tmp_path / "f"
    a_file.write_text("keep")
    for out in (str(a_file), str(a_file / "inside"), ""):
        one_line_refusal(cli("run", "paper-torque", "--out", out), "--out")
    one_line_refusal(cli("tune", "kalman", "--bandwidth", "5", "--write",
                         str(tmp_path / "missing" / "x.toml")), "--write")  # fmt: skip
    one_line_refusal(cli("tune", "kalman", "--bandwidth", "5", "--write", str(tmp_path)),
                     "--write")  # fmt: skip
    # found by a review: an empty --write was taken as none (exit 0, nothing written) and an
    # empty export --out as the default; a file as the folder was said not to exist
    one_line_refusal(cli("tune", "kalman", "--bandwidth", "5", "--write", ""), "empty")
    run = tmp_path / "run"
    assert cli("run", "paper-torque", "--set", "sim.t_end=0.1", "--no-figure", "--out",
               str(run)).returncode == 0  # fmt: skip
    one_line_refusal(cli("export", str(run), "--out", ""), "empty")
    for command in (["tune", "kalman", "--bandwidth", "5", "--write"], ["export", str(run),
                                                                         "--out"]):  # fmt: skip
        one_line_refusal(cli(*command, str(a_file / "x.csv")), "is a file, not a folder")
    assert a_file.read_text() == "keep" and not (run / "log.csv").exists()


def _signals_of_this_process() -> str:
    """The SIGINT lines of /proc/self/status: what a child started from here inherits."""
    with open("/proc/self/status") as fh:
        return " ".join(line.strip() for line in fh if line.startswith(("SigBlk", "SigIgn")))


def _as_a_shell_starts_it() -> None:
    # a terminal starts a command with SIGINT at its default; a shell without job control
    # starts `cmd &` with SIGINT ignored, and a child inherits that (two full runs of the
    # suite started so: the child ignored the interrupt and ran to its end, exit 0)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, [signal.SIGINT])
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def test_an_interrupt_leaves_whole_files_and_says_what_was_written(tmp_path):
    exe = Path(sys.executable).with_name("drillsense")
    out = tmp_path / "o"
    inherited = _signals_of_this_process()
    p = subprocess.Popen([str(exe), "run", "paper-torque", "--no-figure", "--out", str(out),
                          "--set", "sim.t_end=300", "--set", "sim.dt=1e-6"],
                         stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                         preexec_fn=_as_a_shell_starts_it)  # fmt: skip
    time.sleep(3.0)
    assert p.poll() is None  # 3e8 steps: still running
    p.send_signal(signal.SIGINT)
    _, err = p.communicate(timeout=60)
    assert p.returncode == 130, (err, inherited)
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("interrupted:"), err
    assert not list(tmp_path.rglob("*.tmp*"))


def test_an_interrupt_in_the_middle_of_a_write_leaves_the_file_as_it_was(tmp_path):
    """The test above interrupts a run before it writes (found by a review: it cannot see a
    half-written file). Here the interrupt comes inside the write of an output, half of its
    new text written: the folder keeps its old files, whole, and no temporary; the folder's
    lock is let go. Must-differ: a write straight into the file leaves it half written."""
    from drillsense.io import atomic as atomic_io
    from drillsense.io.output import write_run

    out = tmp_path / "o"
    write_run(out, simulate(load_scenario("paper-torque", ["sim.t_end=0.1"])), figure=False)
    before = {f.name: f.read_bytes() for f in out.iterdir()}
    longer = simulate(load_scenario("paper-torque", ["sim.t_end=0.2"]))
    real = atomic_io.atomic

    def cut_short(straight: bool):
        @contextlib.contextmanager
        def write(path):
            with real(path) as tmp:
                yield tmp
                text = tmp.read_bytes()
                (path if straight else tmp).write_bytes(text[: len(text) // 2])
                raise KeyboardInterrupt

        return write

    for straight in (False, True):
        with pytest.MonkeyPatch.context() as mp:
            mp.setattr(atomic_io, "atomic", cut_short(straight))
            with pytest.raises(KeyboardInterrupt):
                write_run(out, longer, figure=False)
        after = {f.name: f.read_bytes() for f in out.iterdir()}
        assert (after == before) is not straight
    with atomic_io.folder_lock(out):  # not held any longer
        pass


# 6. conventions
def test_version_and_python_m():
    from drillsense import __version__

    assert cli("--version").stdout.strip() == f"drillsense {__version__}"
    r = subprocess.run([sys.executable, "-m", "drillsense", "--version"], capture_output=True,
                       text=True, timeout=60)  # fmt: skip
    assert r.returncode == 0 and __version__ in r.stdout


@pytest.mark.parametrize("args", [("run",), ("run", "paper-torque", "--bogus"), ("frobnicate",),
                                  ("run", "paper-torque", "--set")])  # fmt: skip
def test_usage_errors_are_two_plain_lines(args):
    r = cli(*args)
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2 and len(lines) <= 2 and lines[0].startswith("error:"), r.stderr
    assert "╭" not in r.stderr and "Usage:" not in r.stderr
    if args[0] == "run":  # the command's own help (found by a review: --set's pointed to all)
        assert lines[1] == "usage: drillsense run --help", r.stderr


# 7. the library says the same
def test_the_library_takes_names_strings_and_numpy_values():
    res = drillsense.simulate("paper-torque", metrics=False)
    assert len(res.t) > 1
    assert load_scenario("paper-torque", "motor.R=3").motor.R == 3.0
    sc = load_scenario("paper-torque").replace(motor__poles=np.int64(6), load__t=(0.0, 1.0),
                                               load__value=np.array([0.0, 1.0]))  # fmt: skip
    assert sc.motor.poles == 6 and sc.load.t == [0.0, 1.0]
    # a layer's key as layer__N__key (found by a review: a TypeError)
    femur = load_scenario("femur-human-robot")
    assert femur.replace(layer__2__thickness_mm=5).layers[1].thickness_mm == 5.0
    for bad in (lambda: drillsense.simulation.simulate("paper-torque"),
                lambda: load_scenario(3), lambda: load_scenario("paper-torque", [1]),
                lambda: drillsense.simulate(3.5),
                lambda: femur.replace(layer__9__scale=2.0),
                lambda: load_scenario("paper-torque").replace(layer__1__scale=2.0)):  # fmt: skip
        with pytest.raises(ScenarioError):
            bad()


def test_a_folder_that_cannot_be_locked_is_locked_by_its_lock_file(tmp_path, monkeypatch):
    """NFS emulates flock with fcntl locks, whose exclusive lock needs a file open for writing:
    there the folder's own lock fails (EBADF), and its lock file is locked instead."""
    import errno
    import fcntl
    import stat

    from drillsense.io import atomic

    locked, real = [], fcntl.flock

    def flock(fd, op):
        if op == fcntl.LOCK_EX and stat.S_ISDIR(os.fstat(fd).st_mode):
            raise OSError(errno.EBADF, "Bad file descriptor")
        locked.append(os.fstat(fd).st_ino)
        return real(fd, op)

    monkeypatch.setattr(atomic.fcntl, "flock", flock)
    with atomic.folder_lock(tmp_path):
        assert locked == [(tmp_path / atomic.LOCK_FILE).stat().st_ino]


def test_two_writers_into_one_folder_take_turns(tmp_path):
    import threading

    from drillsense.io.atomic import folder_lock
    from drillsense.io.output import write_run

    res = simulate(load_scenario("paper-torque", ["sim.t_end=0.05", "tissue.t=[]",
                                                  "tissue.kind=[]"]), metrics=True)  # fmt: skip
    held = threading.Event()

    def hold():
        with folder_lock(tmp_path):
            held.set()
            time.sleep(1.0)

    other = threading.Thread(target=hold)
    other.start()
    held.wait()
    t0 = time.perf_counter()
    files = write_run(tmp_path, res, figure=False)  # waits for the other writer's lock
    assert time.perf_counter() - t0 > 0.8
    other.join()
    # the lock is the folder's own: only the run's files are left, no lock or temporary file
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(f.name for f in files)


def test_a_kalman_refusal_names_the_encoder_only_where_it_counts():
    """Found by a review: with observer.measurement_noise set, the encoder plays no part in
    the filter, yet the refusal named it as the remedy."""
    r = cli("run", "paper-torque", "--no-figure", "--set", "observer.kind=kalman", "--set",
            "observer.measurement_noise=1e-30", "--set", "sensors.encoder_counts=1024")  # fmt: skip
    line = one_line_refusal(r, "measurement_noise=1e-30")
    assert "encoder_counts" not in line


def test_an_unknown_column_of_a_result_names_the_columns():
    """Found by a review: res["nope"] raised a bare KeyError: 'nope'."""
    from drillsense import load_scenario, simulate

    res = simulate(load_scenario("paper-torque", ["sim.t_end=0.01"]), metrics=False)
    with pytest.raises(KeyError, match="no column 'nope'; the columns: t, omega"):
        res["nope"]


def test_a_step_too_large_for_the_motor_is_refused_with_a_step_every_rule_allows():
    """Found by a newcomer's review: the refusal named L/R/10 alone, and the step it led to
    (4e-6 s) was then refused for drive.control_hz, a key the user never touched. The step it
    names now loads. Must-differ: the largest step below L/R/10 (not a divisor) is refused."""
    import re

    sets = ["motor.L=2.5e-5", "motor.R=0.6"]
    with pytest.raises(ScenarioError, match="L/R/10") as said:
        load_scenario("femur-human-robot", sets)
    named = re.search(r"sim.log_dt: e.g. (\S+) s \(the largest is \S+ s / \d+ = (\S+) s\)",
                      str(said.value))  # fmt: skip
    assert named, said.value
    assert load_scenario("femur-human-robot", [*sets, f"sim.dt={named[1]}"]).sim.dt == 2.5e-6
    assert load_scenario("femur-human-robot", [*sets, f"sim.dt={named[2]}"])
    with pytest.raises(ScenarioError, match="drive.control_hz"):
        load_scenario("femur-human-robot", [*sets, "sim.dt=4e-6"])
    # a second review: under switching PWM the step named was the L/R rule's alone, and with
    # no round divisor a rounded one was named that no rule allowed
    for more in (["drive.pwm=switching", "sim.dt=1e-5"], ["sim.dt=2e-5", "drive.control_hz=3e4"]):
        with pytest.raises(ScenarioError, match="L/R/10") as said:
            load_scenario("femur-human-robot", more)
        found = re.search(r"sim.log_dt: (?:at most \S+ s / \d+ = )?(\S+) s", str(said.value))
        step = found[1]
        assert load_scenario("femur-human-robot", [*more, f"sim.dt={step}"]), said.value
