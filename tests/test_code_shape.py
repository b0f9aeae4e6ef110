"""Code shape (issue 9): no function in mag/ longer than 60 lines, no import cycle, lazy imports only with a reason.

A function's length is ``end_lineno - lineno + 1`` of its ``def`` (decorators excluded, signature and
docstring included), nested functions and methods counted on their own.
"""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
MAX_LINES = 60
MAG = ROOT / "mag"

ALLOWED: set[tuple[str, str]] = set()
"""Functions allowed over the limit while they are being rewritten (none now); the second test fails as
soon as an entry is no longer needed, so the list cannot go stale."""


def long_functions() -> dict[tuple[str, str], int]:
    """(file relative to the repository, function name) -> length in lines, for every function over MAX_LINES."""
    out: dict[tuple[str, str], int] = {}
    for path in sorted((ROOT / "mag").rglob("*.py")):
        tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
        for node in ast.walk(tree):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                length = node.end_lineno - node.lineno + 1
                if length > MAX_LINES:
                    out[(path.relative_to(ROOT).as_posix(), node.name)] = length
    return out


def test_no_function_over_60_lines():
    """Every function of mag/ fits in 60 lines, except the allow-listed ones."""
    over = {key: n for key, n in long_functions().items() if key not in ALLOWED}
    assert not over, "functions over 60 lines (split them into named stages): " + ", ".join(
        f"{file}::{name} ({n} lines)" for (file, name), n in sorted(over.items()))


def test_allow_list_is_not_stale():
    """Each allow-listed function still exists and is still over 60 lines (else remove it from ALLOWED)."""
    stale = sorted(ALLOWED - set(long_functions()))
    assert not stale, "no longer over 60 lines (or gone), remove from ALLOWED: " + ", ".join(
        f"{file}::{name}" for file, name in stale)


def test_the_measure_counts_signature_and_docstring_not_decorators():
    """The length rule on a known snippet: a decorated 3-line function (def, docstring, return) is 3 lines."""
    node = ast.parse('@decorator\ndef f(x):\n    """Doc."""\n    return x\n').body[0]
    assert isinstance(node, ast.FunctionDef) and node.end_lineno - node.lineno + 1 == 3


LAZY_IMPORTS = {
    # optional extras: a clear MagError names the extra when they are missing
    "pandas": "extra mag[pandas]/mag[sweep]", "pyarrow": "extra mag[pandas]/mag[sweep]",
    "dask": "extra mag[sweep]", "distributed": "extra mag[sweep]", "viser": "extra mag[view]",
    # heavy imports that only some commands need (CLI start-up stays under a second)
    "trimesh": "meshes of solids", "scipy": "splines of planner trajectories, rotations of the trace",
    "yourdfpy": "mag inspect",
    "mpl_toolkits": "3D static views", "rich": "sweep progress bar", "click": "typer's click (two spellings)",
    "typer": "typer's click (two spellings)",
    "mag.views.plots": "matplotlib, for the commands that draw", "mag.views.viewer": "mag view",
    "mag.scoring.measure_kernels": "numba's compiled measures: only when they are asked for",
    "mag.physics.chain_inertia": "numba's compiled M and g of the measures: only when they are asked for",
    "mag.views.report": "mag paper", "mag.sweep.run": "mag sweep", "mag.sweep.report": "mag sweep",
    "mag.cli.commands": "after the early signal handlers of mag.cli.main (the commands load Pinocchio and all)",
}
"""Modules that may be imported inside a function, and why; every other import is at module level."""


def _module_level_graph() -> dict[str, set[str]]:
    """mag module -> the mag modules it imports at module level (the package ``mag`` itself excluded)."""
    mods = {}
    for p in MAG.rglob("*.py"):
        name = ".".join(p.relative_to(ROOT).with_suffix("").parts).removesuffix(".__init__")
        mods[name] = p
    graph: dict[str, set[str]] = {}
    for name, p in mods.items():
        deps: set[str] = set()
        for node in ast.parse(p.read_text(encoding="utf-8")).body:
            if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("mag"):
                deps |= {m for m in [node.module, *(f"{node.module}.{a.name}" for a in node.names)] if m in mods}
            elif isinstance(node, ast.Import):
                deps |= {a.name for a in node.names if a.name in mods}
        graph[name] = deps - {"mag"}
    return graph


def test_no_import_cycle_between_modules():
    """The module-level imports of mag form no cycle (the package __init__ aside, which loads first)."""
    graph, state, cycles = _module_level_graph(), {}, []

    def visit(u: str, stack: list[str]) -> None:
        state[u] = 1
        stack.append(u)
        for v in sorted(graph[u]):
            if state.get(v) == 1:
                cycles.append(" -> ".join(stack[stack.index(v):] + [v]))
            elif v not in state:
                visit(v, stack)
        stack.pop()
        state[u] = 2

    for u in sorted(graph):
        if u not in state:
            visit(u, [])
    assert not cycles, cycles


def test_function_level_imports_have_a_reason():
    """An import inside a function is an optional extra, a heavy module few commands need, or a cycle
    breaker listed in LAZY_IMPORTS; everything else is imported at the top of its module."""
    found = []
    for path in sorted(MAG.rglob("*.py")):
        for fn in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if not isinstance(fn, (ast.FunctionDef, ast.AsyncFunctionDef)):
                continue
            for node in ast.walk(fn):
                if isinstance(node, ast.ImportFrom) and node.module:
                    names = [node.module] if node.module != "mag" else [f"mag.{a.name}" for a in node.names]
                elif isinstance(node, ast.Import):
                    names = [a.name for a in node.names]
                else:
                    continue
                for name in names:
                    if not any(name == k or name.startswith(k + ".") for k in LAZY_IMPORTS):
                        found.append(f"{path.relative_to(ROOT)}:{node.lineno} {name}")
    assert not found, found


WINGS = ("ground", "inputs", "physics", "feasibility", "scoring", "results", "entry", "views", "sweep", "cli")
"""mag's wings from the bottom up (docs/architecture.md): a module may import its own wing and those below."""

ENTRY_POINTS = {"mag.evaluate", "mag.coop"}
"""The two entry points at the top of the package (one arm, several arms)."""


def wing_of(module: str) -> str | None:
    """The wing of a mag module: its sub-package, ``entry`` for the entry points, ``ground`` for the other
    top-level modules (errors, tolerances, budgets, ...); None for the package ``mag`` itself and its ``__main__``
    (``python -m mag``: the command line, above every wing)."""
    parts = module.split(".")
    if len(parts) >= 2 and parts[1] in WINGS:
        return parts[1]
    if module in ENTRY_POINTS:
        return "entry"
    return None if module in ("mag", "mag.__main__") else "ground"


def _all_imports() -> list[tuple[str, str]]:
    """(importer, imported) between mag modules, module level and inside functions alike."""
    mods = {".".join(p.relative_to(ROOT).with_suffix("").parts).removesuffix(".__init__"): p for p in MAG.rglob("*.py")}
    edges = []
    for name, p in mods.items():
        for node in ast.walk(ast.parse(p.read_text(encoding="utf-8"))):
            if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("mag"):
                deps = [m for m in [node.module, *(f"{node.module}.{a.name}" for a in node.names)] if m in mods]
            elif isinstance(node, ast.Import):
                deps = [a.name for a in node.names if a.name in mods]
            else:
                continue
            edges += [(name, d) for d in deps if d != "mag"]
    return edges


def test_every_module_lives_in_a_wing():
    """ls mag shows the wings: besides the package files, the top level holds only the entry points and the
    ground floor (listed here, so that a new top-level module is a decision)."""
    top = sorted(p.stem for p in MAG.glob("*.py") if p.stem not in ("__init__", "__main__"))
    assert top == ["_arrays", "_atomic", "allocator", "blas", "budget", "coop", "evaluate", "exceptions", "openmp",
                   "options", "quiet", "reasons", "tolerances"]
    assert sorted(p.name for p in MAG.iterdir() if p.is_dir() and (p / "__init__.py").is_file()) == sorted(
        w for w in WINGS if w not in ("ground", "entry"))


def test_imports_run_down_the_wings():
    """cli -> sweep -> views -> entry points -> results -> scoring -> feasibility -> physics -> inputs -> ground:
    no module imports a wing above its own (function-level imports included)."""
    upward = sorted({f"{a} ({wing_of(a)}) -> {b} ({wing_of(b)})" for a, b in _all_imports()
                     if wing_of(a) is not None and WINGS.index(wing_of(b)) > WINGS.index(wing_of(a))})
    assert not upward, upward


def test_the_wing_rule_catches_an_upward_import():
    """The rule itself: a physics module importing the pipeline, or the ground floor importing an input, fails."""
    assert WINGS.index(wing_of("mag.scoring.pipeline")) > WINGS.index(wing_of("mag.physics.peaks"))
    assert WINGS.index(wing_of("mag.inputs.robot")) > WINGS.index(wing_of("mag.budget"))
    assert wing_of("mag.evaluate") == "entry" and wing_of("mag.cli.commands") == "cli" and wing_of("mag") is None
