"""The layer contract: imports inside ``src/carpus`` point one way, and ``import carpus``
stays light.

Every ``import`` of a carpus module in ``src/carpus`` (at module level and inside
functions; imports under ``if TYPE_CHECKING:`` are types only and are not counted) is
mapped to its layer, in the order of issue 14:

    base -> spec -> model -> geometry | muscles | activation -> compile
         -> dynamics | optimization -> models -> io -> emg | study -> plot -> cli -> carpus

A module may import its own layer's modules and any lower layer's. An import of a higher
layer fails the test, unless it is in :data:`ALLOWED` with a reason; so does a two-way
dependency between sibling packages of one layer (``geometry`` and ``muscles`` importing
each other would be a cycle), and an :data:`ALLOWED` entry that no longer occurs (so the
list only shrinks). The package ``carpus`` itself (``src/carpus/__init__.py``) is the
public facade above everything; modules inside must not import it.
"""

from __future__ import annotations

import ast
import functools
import subprocess
import sys
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src"

#: Layers, lowest first: (name, module prefixes). ``|`` joins siblings of one layer.
LAYERS: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("base", ("carpus.errors", "carpus.status", "carpus._readonly", "carpus._compiled",
              "carpus._lazy", "carpus._readers", "carpus._version", "carpus._deprecated",
              "carpus._types")),
    ("spec", ("carpus.spec",)),
    ("model", ("carpus.model", "carpus.physiology", "carpus.state", "carpus.editing")),
    ("geometry | muscles | activation", ("carpus.geometry", "carpus.muscles", "carpus.activation")),
    ("compile", ("carpus.compiler",)),
    ("dynamics | optimization", ("carpus.dynamics", "carpus.optimization")),
    ("models", ("carpus.models",)),
    ("io", ("carpus.io",)),
    ("emg | study", ("carpus.emg", "carpus.study")),
    ("plot", ("carpus.plot",)),
    ("cli", ("carpus.cli", "carpus.__main__")),
    ("facade", ("carpus",)),
)

#: Known upward imports, to be removed: (importing module, imported module) -> reason.
#: The test fails on any upward import not listed here, and on a listed one that is gone.
#: Empty: a lower layer that needs a higher one's code gets it through a registry that the
#: higher layer (or the facade) fills, as ``carpus._readers`` does for model files.
ALLOWED: dict[tuple[str, str], str] = {}


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(SRC).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


MODULES = {_module_name(p): p for p in sorted((SRC / "carpus").rglob("*.py"))}


def _type_checking(node: ast.If) -> bool:
    t = node.test
    return (isinstance(t, ast.Name) and t.id == "TYPE_CHECKING") or (
        isinstance(t, ast.Attribute) and t.attr == "TYPE_CHECKING")


def _imports(module: str, path: Path) -> list[tuple[str, int]]:
    """(imported carpus module, line) of every run-time import in ``path``."""
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    found: list[tuple[str, int]] = []

    def visit(node: ast.AST) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.If) and _type_checking(child):
                for c in child.orelse:
                    visit_one(c)
                continue
            visit_one(child)

    def visit_one(node: ast.AST) -> None:
        if isinstance(node, ast.Import):
            found.extend((a.name, node.lineno) for a in node.names if a.name.split(".")[0] == "carpus")
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            if target.split(".")[0] == "carpus":
                for a in node.names:  # ``from carpus import io``: the submodule
                    sub = f"{target}.{a.name}"
                    found.append((sub if sub in MODULES else target, node.lineno))
        elif isinstance(node, ast.Call) and getattr(node.func, "attr", getattr(node.func, "id", "")) \
                == "import_module" and node.args and isinstance(node.args[0], ast.Constant) \
                and str(node.args[0].value).startswith("carpus."):
            found.append((str(node.args[0].value), node.lineno))
        visit(node)

    visit(ast.parse(path.read_text(encoding="utf-8")))
    return found


def layer_of(module: str) -> tuple[int, str]:
    """(layer index, sibling package) of a carpus module: the longest matching prefix."""
    best: tuple[int, int, str] | None = None
    for k, (_, prefixes) in enumerate(LAYERS):
        for p in prefixes:
            if (module == p or module.startswith(p + ".")) and (best is None or len(p) > best[0]):
                best = (len(p), k, p)
    if best is None:
        raise AssertionError(f"module {module} has no layer: add it to LAYERS in {__file__}")
    return best[1], best[2]


@functools.cache
def _graph() -> list[tuple[str, str, int]]:
    return [(m, t, line) for m, p in MODULES.items() for t, line in _imports(m, p)]


def test_every_module_has_a_layer():
    for m in MODULES:
        layer_of(m)


def test_imports_point_down_the_layers():
    upward: dict[tuple[str, str], list[int]] = {}
    for importer, imported, line in _graph():
        if importer == "carpus":
            continue  # the facade re-exports everything
        (li, _), (lj, _) = layer_of(importer), layer_of(imported)
        if lj > li:
            upward.setdefault((importer, imported), []).append(line)
    new = {k: v for k, v in upward.items() if k not in ALLOWED}
    gone = [k for k in ALLOWED if k not in upward]
    lines = [f"  {a} (layer {LAYERS[layer_of(a)[0]][0]}) imports {b} (layer "
             f"{LAYERS[layer_of(b)[0]][0]}) at line(s) {', '.join(map(str, v))}"
             for (a, b), v in sorted(new.items())]
    assert not new, "upward imports (fix them, or list them in ALLOWED with a reason):\n" + "\n".join(lines)
    assert not gone, f"ALLOWED entries that no longer occur (remove them): {gone}"


def test_sibling_packages_do_not_import_each_other_both_ways():
    pairs: set[tuple[str, str]] = set()
    for importer, imported, _ in _graph():
        (li, a), (lj, b) = layer_of(importer), layer_of(imported)
        if li == lj and a != b:
            pairs.add((a, b))
    cycles = sorted({tuple(sorted(p)) for p in pairs if (p[1], p[0]) in pairs})
    assert not cycles, f"sibling packages import each other (a cycle): {cycles}"


def test_import_carpus_loads_no_heavy_optional_part():
    """``import carpus`` loads neither the lazy subpackages nor their dependencies.

    Warm import time, measured with ``python -X importtime -c "import carpus"`` (not
    asserted: the machine is shared): see CONTRIBUTING.md.
    """
    heavy = ("carpus.emg", "carpus.study", "carpus.plot", "carpus.cli", "lxml", "matplotlib",
             "dask", "distributed", "pyarrow", "opensim", "mujoco", "ezc3d", "pandas")
    code = ("import sys, carpus; print(' '.join(sorted(m for m in sys.modules if m.split('.')[0] "
            "in {'lxml', 'matplotlib', 'dask', 'distributed', 'pyarrow', 'opensim', 'mujoco', "
            "'ezc3d', 'pandas'} or m.startswith(('carpus.emg', 'carpus.study', 'carpus.plot', "
            "'carpus.cli')))))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    loaded = out.stdout.split()
    assert not loaded, f"import carpus loaded {sorted({m.split('.')[0] if not m.startswith('carpus') else m for m in loaded})} (heavy: {heavy})"


@pytest.mark.parametrize("name", ["read_osim", "write_osim"])
def test_the_lazy_functions_are_reachable(name):
    import carpus
    from carpus.io import osim, osim_write

    assert getattr(carpus, name) is {"read_osim": osim.read_osim, "write_osim": osim_write.write_osim}[name]
