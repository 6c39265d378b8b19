"""The house's rules, checked on the source: import layers, short functions, one layout."""

import ast
import importlib
from pathlib import Path

import pytest

PKG = Path(__file__).resolve().parents[1] / "src" / "drillsense"

# lowest first: a module may import from its own layer or below, never from above
LAYERS = [
    ["errors", "params", "_cache"],
    ["motor", "drive", "inverter", "sensors", "tissue", "detection", "observers"],
    ["scenario"],
    ["layout"],
    ["kernel"],
    ["result"],
    ["metrics"],
    ["simulation"],
    ["io"],
    ["reproduce", "compare", "bench"],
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


OWNERS = ["motor", "drive", "inverter", "sensors", "detection", "tissue", "observers.pid",
          "observers.statespace", "observers.estimates"]  # fmt: skip


@pytest.mark.parametrize("owner", OWNERS)
def test_each_owners_slots_fit_its_block(owner):
    mod = importlib.import_module(f"drillsense.{owner}")
    for kind in ("P", "S"):
        size = getattr(mod, f"{kind}_SIZE", None) or getattr(mod, f"{kind}_HEAD", None)
        slots = {k: v for k, v in vars(mod).items() if k.startswith(f"{kind}_") and type(v) is int
                 and k not in (f"{kind}_SIZE", f"{kind}_HEAD")}  # fmt: skip
        if size is None:
            assert slots == {}, f"{owner}: {kind} slots without a {kind}_SIZE"
            continue
        assert all(0 <= v < size for v in slots.values()), (owner, kind, slots)


def test_layout_places_every_block_once():
    from drillsense import layout

    for blocks, at, total in ((layout.PARAM_BLOCKS, layout.P_AT, layout.N_P),
                              (layout.STATE_BLOCKS, layout.S_AT, layout.N_S)):  # fmt: skip
        spans = sorted((at[name], at[name] + size) for name, size in blocks.items())
        assert spans[0][0] == 0 and spans[-1][1] == total
        assert all(a[1] == b[0] for a, b in zip(spans, spans[1:], strict=False)), "gap or overlap"


def test_no_literal_offsets_into_the_kernel_vectors():
    """Slots are named: no p[3], s[12] or p[P_X + 8] outside the owners' own blocks."""
    for name in ("kernel.py", "simulation.py", "layout.py", "bench/scipy_reference.py"):
        for node in ast.walk(ast.parse((PKG / name).read_text())):
            if isinstance(node, ast.Subscript) and isinstance(node.value, ast.Name):
                if node.value.id in ("p", "s", "st"):
                    lits = [n for n in ast.walk(node.slice) if isinstance(n, ast.Constant)]
                    assert lits == [], f"{name}: literal offset {ast.unparse(node)}"
