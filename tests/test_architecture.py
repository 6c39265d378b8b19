"""The house's rules, checked on the source: import layers, short functions, one layout."""

import ast
import importlib
from pathlib import Path

import numpy as np
import pytest

PKG = Path(__file__).resolve().parents[1] / "src" / "drillsense"

# lowest first: a module may import from its own layer or below, never from above
LAYERS = [
    ["errors", "params", "_cache", "_blas", "background"],
    [
        "motor",
        "drive",
        "inverter",
        "sensors",
        "tissue",
        "detection",
        "observers",
        "drilling",
        "limits",
        "logformat",
    ],
    ["scenario"],
    ["layout"],
    ["kernel"],
    ["result"],
    ["metrics"],
    ["simulation", "streaming"],
    ["io"],
    ["reproduce", "linear_column", "compare", "bench", "observe", "export_c", "campaign"],
    ["cli", "__main__", "__init__"],
]
RANK = {name: k for k, layer in enumerate(LAYERS) for name in layer}


def modules():
    for path in sorted(PKG.rglob("*.py")):
        yield path, ".".join(path.relative_to(PKG).with_suffix("").parts)


def rank(dotted: str) -> int:
    return RANK[dotted.split(".")[0]]


def imported(path: Path, dotted: str) -> list[str]:
    """The package's modules that a file imports (relative or absolute)."""
    here = dotted.split(".")[:-1]
    out = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = here[: len(here) - (node.level - 1)] if node.level > 1 else here
                target = ".".join(base + ([node.module] if node.module else []))
                names = [target] if node.module else [".".join(base + [a.name]) for a in node.names]
                out += [n for n in names if n]
                if not node.module:
                    continue
                out += [f"{target}.{a.name}" for a in node.names
                        if (PKG / target.replace(".", "/") / f"{a.name}.py").exists()]  # fmt: skip
            elif node.module and node.module.startswith("drillsense"):
                out.append(node.module.removeprefix("drillsense").lstrip(".") or "__init__")
        elif isinstance(node, ast.Import):
            out += [a.name.removeprefix("drillsense.") for a in node.names
                    if a.name.startswith("drillsense")]  # fmt: skip
    return [m for m in out if m]


def test_every_module_has_a_layer():
    for _, dotted in modules():
        assert dotted.split(".")[0] in RANK, (
            f"{dotted}: give it a layer in LAYERS and ARCHITECTURE.md"
        )


def test_no_module_imports_one_above_it():
    bad = []
    for path, dotted in modules():
        for target in imported(path, dotted):
            if rank(target) > rank(dotted):
                bad.append(f"{dotted} imports {target}")
    assert bad == []


def test_the_layer_check_can_fail(tmp_path):
    """Must-differ: an import from above, relative or absolute, is seen."""
    path = tmp_path / "motor.py"
    path.write_text("from .simulation import simulate\nimport drillsense.cli\n")
    assert imported(path, "motor") == ["simulation", "cli"]


def test_no_function_over_100_lines():
    long = []
    for path, dotted in modules():
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                n = node.end_lineno - node.lineno + 1
                if n > 100:
                    long.append(f"{dotted}.{node.name}: {n} lines")
    assert long == []


def test_observers_init_only_reexports():
    tree = ast.parse((PKG / "observers" / "__init__.py").read_text())
    for node in tree.body:
        doc = isinstance(node, ast.Expr) and isinstance(node.value, ast.Constant)
        all_ = isinstance(node, ast.Assign) and [t.id for t in node.targets] == ["__all__"]
        assert doc or all_ or isinstance(node, ast.ImportFrom), ast.dump(node)[:80]


OWNERS = ["layout", "motor", "drive", "inverter", "sensors", "detection", "tissue",
          "observers.pid", "observers.statespace", "observers.estimates",
          "observers.dispatch", "drilling.feed"]  # fmt: skip


def sizes(mod, kind: str) -> dict[str, int]:
    """The block sizes a module declares: P_SIZE, P_HEAD (the observers' shared head), or
    P_RUN_SIZE (the run's own block in layout.py)."""
    names = (f"{kind}_SIZE", f"{kind}_RUN_SIZE", f"{kind}_HEAD")
    return {n: getattr(mod, n) for n in names if isinstance(getattr(mod, n, None), int)}


def slots_of(mod, kind: str) -> dict[str, int]:
    """The P_* or S_* slots a module declares, without its sizes and (in layout.py) without
    the blocks' offsets."""
    not_slots = set(sizes(mod, kind))
    if hasattr(mod, "PARAM_BLOCKS"):
        blocks = mod.PARAM_BLOCKS if kind == "P" else mod.STATE_BLOCKS
        not_slots |= {f"{kind}_{name.upper()}" for name in blocks}
    return {k: v for k, v in vars(mod).items()
            if k.startswith(f"{kind}_") and type(v) is int and k not in not_slots}  # fmt: skip


@pytest.mark.parametrize("owner", OWNERS)
def test_each_owners_slots_fit_its_block(owner):
    mod = importlib.import_module(f"drillsense.{owner}")
    for kind in ("P", "S"):
        size, slots = sizes(mod, kind), slots_of(mod, kind)
        if not size:
            assert slots == {}, f"{owner}: {kind} slots without a size"
            continue
        limit = next(iter(size.values()))  # P_SIZE before P_HEAD (dispatch imports both)
        assert all(0 <= v < limit for v in slots.values()), (owner, kind, slots, limit)
        if owner not in ("observers.statespace", "observers.dispatch"):  # ranges, offsets
            assert len(set(slots.values())) == len(slots), f"{owner}: two {kind} slots coincide"


SCENARIOS = [
    ("paper-torque", []),
    ("paper-friction", []),
    ("paper-torque", ["observer.kind=dob"]),
    ("paper-torque", ["observer.kind=eso"]),
    ("paper-torque", ["observer.kind=kalman"]),
    ("paper-torque", ['drive.pwm="switching"', "sim.dt=1e-6", "drive.mode=voltage"]),
    ("femur-human-robot", []),
    ("femur-human-hand", []),
    ("femur-human-force", []),
]


@pytest.mark.parametrize("name,sets", SCENARIOS)
def test_pack_writes_every_slot(name, sets):
    """The vectors start as NaN: a slot that its owner declares and never writes stays NaN."""
    from drillsense import load_scenario
    from drillsense.layout import pack

    ki = pack(load_scenario(name, sets))
    assert np.all(np.isfinite(ki.p)) and np.all(np.isfinite(ki.s))


def test_pack_check_can_fail(monkeypatch):
    from drillsense import detection, load_scenario
    from drillsense.layout import pack

    monkeypatch.setattr(detection, "init_state", lambda block: None)
    assert not np.all(np.isfinite(pack(load_scenario("paper-torque")).s))


# the kernel's vectors and the views of their blocks, by the names the code gives them
VECTORS = {"p", "s", "st", "mp", "dp", "ip", "sp", "detp", "obs_params", "obs_state",
           "det_state", "ms", "vs", "ts", "ds", "r", "run", "os_head", "fp", "fs"}  # fmt: skip


def test_no_literal_offsets_into_the_kernel_vectors():
    """Slots are named: no p[3], vs[2] or p[P_X + 8] in the kernel and the code around it."""
    for name in ("kernel.py", "simulation.py", "layout.py", "bench/scipy_reference.py"):
        for node in ast.walk(ast.parse((PKG / name).read_text())):
            if isinstance(node, ast.Subscript) and isinstance(node.value, ast.Name):
                if node.value.id in VECTORS:
                    lits = [n for n in ast.walk(node.slice) if isinstance(n, ast.Constant)]
                    assert lits == [], f"{name}: literal offset {ast.unparse(node)}"


def test_log_columns_are_named_in_order():
    from drillsense import kernel

    for j, name in enumerate(kernel.COLUMNS):
        assert getattr(kernel, "C_" + name.upper()) == j


BOUNDS_RUNS = """
import numpy as np
from numba import njit
from drillsense import load_scenario, simulate
from drillsense.kernel import _block
from drillsense.streaming import StreamingObserver

@njit(_nrt=False)
def past(v):  # must differ: a slot past its block is caught under these settings
    _block(v, 2, 2)[2] = 7.0

try:
    past(np.zeros(6))
    raise SystemExit("a write past a block was not caught")
except IndexError:
    pass
short = ["sim.t_end=0.2"]
cases = [("paper-torque", []), ("paper-torque", ["drive.control=continuous"]),
         ("paper-torque", ["drive.pwm=switching", "sim.dt=2.5e-6", "sim.log_dt=1e-3"]),
         ("femur-human-force", []), ("femur-human-hand", ["sensors.depth_hz=1000"]),
         ("femur-human-robot", ["observer.kind=eso"]), ("femur-human-robot", ["observer.kind=dob"]),
         ("femur-human-robot", ["observer.kind=pid"])]
for name, sets in cases:
    res = simulate(load_scenario(name, short + sets + ["sim.log_dt=5e-5"]))
    if "drive.control=continuous" not in sets and "drive.pwm=switching" not in sets:
        obs = StreamingObserver(res.scenario)
        extra = {k: res[c] for k, c in (("thrust", "thrust_sensor"), ("depth", "depth_gauge"))
                 if k in obs.needs}
        obs.run(res.t, res["i_a"], res["i_b"], res["theta_m"], res["i_c"], **extra)
print("ok")
"""


def test_no_compiled_loop_writes_past_its_block(tmp_path):
    """Every kernel variant (discrete and continuous control, switching PWM, each observer
    kind, the force sensor and the depth gauge) and the streaming observer's loop, compiled
    with numba's bounds checks on (NUMBA_BOUNDSCHECK=1, a cache of its own): a slot read or
    written past its block's end raises IndexError instead of touching the next block (a
    review found the views' sizes alone catch nothing: the checks are off in the shipped
    build, for speed). Must-differ: a write one past a 2-slot view is caught."""
    import os
    import subprocess
    import sys

    env = dict(os.environ, NUMBA_BOUNDSCHECK="1", NUMBA_CACHE_DIR=str(tmp_path))
    r = subprocess.run([sys.executable, "-c", BOUNDS_RUNS], capture_output=True, text=True,
                       env=env, timeout=900)  # fmt: skip
    assert r.returncode == 0 and r.stdout.strip().endswith("ok"), r.stderr[-3000:]
