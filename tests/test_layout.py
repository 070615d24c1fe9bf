"""The package's shape: every import runs downhill along the data flow, and no module imports itself
back through a circle.

Stages (``src/gaiacbp/<stage>``) are ranked in the order data flow through them; a module may
import its own stage and stages of lower rank, never a higher one or another stage of its rank.
The walk reads the source with ``ast`` (imports inside functions count too) and resolves relative
imports, so nothing is imported to check it.
"""

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "src" / "gaiacbp"

RANK = {
    "_jax": 0,
    "campaign": 0.5,  # uses io only (a stage may not import another of its own rank)
    "io": 0,
    "physics": 1,
    "population": 2,
    "astrometry": 3,
    "config": 4,
    "yields": 5,
    "survey": 5.5,  # a real search: astrometry + yields below, inference above
    "inference": 6,
    "plots": 7,
    "cli": 8,
}


def module_name(path: Path) -> str:
    parts = ["gaiacbp", *path.relative_to(PACKAGE).with_suffix("").parts]
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def modules() -> dict[str, Path]:
    return {module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}


def imported_modules(name: str, path: Path, known: set[str]) -> set[str]:
    """gaiacbp modules that ``name`` imports (``from x import y`` counts x.y if x.y is a module)."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found = set()
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.Import):
            found.update(a.name for a in node.names if a.name.startswith("gaiacbp"))
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            if not target.startswith("gaiacbp"):
                continue
            found.add(target)
            found.update(f"{target}.{a.name}" for a in node.names if f"{target}.{a.name}" in known)
    return {m for m in found if m in known and m != name}


def stage(name: str) -> str | None:
    parts = name.split(".")
    return parts[1] if len(parts) > 1 else None


def import_graph() -> dict[str, set[str]]:
    mods = modules()
    return {n: imported_modules(n, p, set(mods)) for n, p in mods.items()}


def test_every_stage_is_ranked():
    stages = {stage(n) for n in modules()} - {None}
    assert stages == set(RANK), f"unranked {stages - set(RANK)}, missing {set(RANK) - stages}"


def test_imports_run_downhill():
    upward = []
    for name, targets in import_graph().items():
        here = stage(name)
        if here is None:  # the top-level package loads its stages lazily (importlib)
            continue
        for t in targets:
            there = stage(t)
            if there is None:
                upward.append(f"{name} -> {t} (the top-level package)")
            elif there != here and RANK[there] >= RANK[here]:
                upward.append(f"{name} ({here}, rank {RANK[here]}) -> {t} ({there}, rank "
                              f"{RANK[there]})")
    assert not upward, "imports against the data flow:\n" + "\n".join(sorted(upward))


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    state: dict[str, int] = {}  # 1: on the stack, 2: done
    stack: list[str] = []

    def visit(n):
        state[n] = 1
        stack.append(n)
        for m in sorted(graph.get(n, ())):
            if state.get(m) == 1:
                return stack[stack.index(m):] + [m]
            if m not in state and (cycle := visit(m)):
                return cycle
        stack.pop()
        state[n] = 2
        return None

    for n in sorted(graph):
        if n not in state and (cycle := visit(n)):
            return cycle
    return None


def test_no_import_cycles():
    graph = {n: {t for t in ts if not n.startswith(t + ".")} for n, ts in import_graph().items()}
    # a module importing its own package's __init__ is how re-exports work, not a circle
    cycle = find_cycle(graph)
    assert cycle is None, "import cycle: " + " -> ".join(cycle)


@pytest.mark.parametrize(
    "graph, expected",
    [
        ({"a": {"b"}, "b": {"c"}, "c": {"a"}}, ["a", "b", "c", "a"]),
        ({"a": {"b"}, "b": {"c"}, "c": set()}, None),
    ],
)
def test_cycle_finder(graph, expected):
    assert find_cycle(graph) == expected


def test_walker_sees_relative_and_nested_imports(tmp_path):
    src = tmp_path / "m.py"
    src.write_text("from .x import y\n\ndef f():\n    from gaiacbp.inference.fit import z\n")
    known = {"gaiacbp.physics.x", "gaiacbp.inference.fit", "gaiacbp.physics.x.y"}
    name = "gaiacbp.physics.m"
    assert imported_modules(name, src, known) == known


# --- room sizes, tests that mirror the package, no file opened in the numerical stages -------

MAX_MODULE_LINES = 600
MAX_FUNCTION_LINES = 80  # of code: a function's docstring (its numpydoc sections) not counted
# the modules of yields, inference and astrometry that may open a file: the readers and writers
# of the package's formats (io, below them, is the other) and the campaign driver
FILE_MODULES = {"gaiacbp.astrometry.epochs", "gaiacbp.astrometry.epochs.archive",
                "gaiacbp.astrometry.epochs.archive_out",
                "gaiacbp.astrometry.epochs.tables", "gaiacbp.inference.catalogue"}
OPENS_FILES = ("open", "read_text", "write_text", "read_bytes", "write_bytes", "read_table",
               "write_table", "read", "write", "to_netcdf", "savefig", "load", "save")


def _code_lines(fn: ast.FunctionDef) -> int:
    doc = fn.body[0] if (fn.body and isinstance(fn.body[0], ast.Expr)
                         and isinstance(fn.body[0].value, ast.Constant)
                         and isinstance(fn.body[0].value.value, str)) else None
    n = fn.end_lineno - fn.lineno + 1
    return n - (doc.end_lineno - doc.lineno + 1 if doc else 0)


def test_rooms_are_small():
    big = {name: n for name, p in modules().items()
           if (n := len(p.read_text().splitlines())) > MAX_MODULE_LINES}
    assert not big, f"modules over {MAX_MODULE_LINES} lines: {big}"
    long = {f"{name}:{node.name}": _code_lines(node) for name, p in modules().items()
            for node in ast.walk(ast.parse(p.read_text()))
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef)
            and _code_lines(node) > MAX_FUNCTION_LINES}
    assert not long, f"functions over {MAX_FUNCTION_LINES} lines of code: {long}"


def test_numerical_stages_open_no_file():
    """yields, inference and astrometry read and write files only in their readers and
    writers."""
    found = []
    for name, p in modules().items():
        if name.split(".")[1:2] not in (["yields"], ["inference"], ["astrometry"]) or (
                name in FILE_MODULES):
            continue
        for node in ast.walk(ast.parse(p.read_text())):
            if isinstance(node, ast.Call):
                f = node.func
                called = f.attr if isinstance(f, ast.Attribute) else getattr(f, "id", "")
                if called in OPENS_FILES and not (isinstance(f, ast.Attribute)
                                                  and called in ("read", "write", "load", "save")
                                                  and getattr(f.value, "id", "") in ("np",)):
                    found.append(f"{name}:{node.lineno} {called}()")
    assert not found, found


def test_tests_mirror_the_package():
    """Every test module of a stage lives in tests/<stage>/, and every such folder is a stage."""
    tests = PACKAGE.parents[1] / "tests"
    stages = {p.name for p in PACKAGE.iterdir() if p.is_dir() and (p / "__init__.py").exists()}
    folders = {p.name for p in tests.iterdir() if p.is_dir() and p.name != "data"
               and not p.name.startswith((".", "__"))}
    assert folders <= stages, folders - stages
    top = {p.stem for p in tests.glob("test_*.py")}
    assert not top & {f"test_{s}" for s in stages}, "stage tests belong in tests/<stage>/"
