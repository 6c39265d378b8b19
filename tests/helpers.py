"""What several test files share: a load step scenario, the normalised RMS error, and the C
export built and run."""

import ctypes
import shutil
import subprocess

import numpy as np

CC = shutil.which("cc") or shutil.which("gcc") or shutil.which("clang")
C_FLAGS = [
    "-std=c99",
    "-O2",
    "-Wall",
    "-Wextra",
    "-Werror",
    "-pedantic",
    "-Wdouble-promotion",
    "-Wconversion",
]  # float32: never a silent double (a Cortex-M4F has none)

# a 1.5 N*m load step at 0.2 s, no tissue events: the observer's step response
STEP = ["sim.t_end=2.0", "load.t=[0.0, 0.2, 0.2]", "load.value=[0.0, 0.0, 1.5]", "tissue.t=[]",
        "tissue.kind=[]"]  # fmt: skip


def nrms(a, b, centred: bool = False):
    """RMS of a - b over the RMS of b (``centred``: over b's swing, its standard deviation)."""
    scale = b - np.mean(b) if centred else b
    return np.sqrt(np.mean((a - b) ** 2)) / np.sqrt(np.mean(scale**2))


def cortex(sigma: float, t_end: float, seed: int = 0):
    """0.5 s of soft tissue (below the floor), then a cortex at 20 mN*m whose level varies by
    ``sigma`` (white, relative), sampled at 1 ms."""
    t = np.arange(0.0, t_end, 1e-3)
    noise = np.random.default_rng(seed).standard_normal(len(t))
    return t, np.where(t < 0.5, 0.001, 0.02 * (1.0 + sigma * noise))


def build_c(sc, folder, float32: bool = False):
    """The scenario's export-c, compiled with the system's compiler as a shared library."""
    from drillsense.export_c import export_c

    assert CC is not None, "no C compiler (cc, gcc, clang) found"
    _, c = export_c(sc, folder, float32)
    lib = c.with_suffix(".so")
    cmd = [CC, *C_FLAGS, "-shared", "-fPIC", str(c), "-o", str(lib), "-lm"]
    subprocess.run(cmd, check=True, capture_output=True)
    return ctypes.CDLL(str(lib))


def c_events(lib, signals, readings=(), state=None):
    """(code, t) of every event ds_step gives over ``signals`` (t, i_a, i_b, i_c, theta_m
    arrays) with the sensors' ``readings`` (arrays, in the step's order) after theta_m,
    one call a sample as a control interrupt makes them; ``state``: a ds_observer's buffer
    (a new one, initialised, by default)."""
    if state is None:
        state = ctypes.create_string_buffer(8 * 64)  # larger than ds_observer
        lib.ds_init(state)
    lib.ds_step.restype = ctypes.c_int
    d = ctypes.c_double
    t_hat, b_hat = d(), d()
    out = ctypes.byref(t_hat), ctypes.byref(b_hat)
    columns = [np.asarray(x, float).tolist() for x in (*signals, *readings)]
    got = []
    for row in zip(*columns, strict=True):
        code = lib.ds_step(state, *map(d, row), *out)
        if code:
            got.append((code, round(row[0], 9)))
    return got
