"""Every Sphinx cross-reference in the package's docstrings names something that exists.

A ``:func:`` / ``:mod:`` / ``:class:`` / ``:data:`` / ``:attr:`` / ``:meth:`` target is resolved as
Sphinx would: a dotted path from ``gaiacbp`` is imported (module, then attributes); a target
with a leading ``.`` is taken relative to the module's package; a bare name is looked up in the
module that holds the docstring (its own definitions and imports). ``~`` only shortens the
rendered text and is ignored.
"""

import ast
import importlib
import pkgutil
import re

import pytest

import gaiacbp

ROLE = re.compile(r":(?:func|mod|class|data|attr|meth|exc):`~?([^`<>]+?)`")


def _modules() -> list[str]:
    names = ["gaiacbp"]
    for info in pkgutil.walk_packages(gaiacbp.__path__, "gaiacbp."):
        names.append(info.name)
    return names


def _docstrings(module) -> list[str]:
    tree = ast.parse(open(module.__file__, encoding="utf-8").read())
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Module | ast.ClassDef | ast.FunctionDef | ast.AsyncFunctionDef):
            doc = ast.get_docstring(node, clean=False)
            if doc:
                out.append(doc)
    return out


def _import_path(parts: list[str]) -> bool:
    """Whether the dotted path ``parts`` imports: its longest importable module prefix, then
    attributes."""
    for i in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:i]))
        except ImportError:
            continue
        for p in parts[i:]:
            if not hasattr(obj, p):
                return False
            obj = getattr(obj, p)
        return True
    return False


def _resolve(target: str, module) -> bool:
    target = re.sub(r"\s+", "", target).rstrip("()")
    if target.startswith("."):
        package = module.__name__ if module.__file__.endswith("__init__.py") else (
            module.__name__.rpartition(".")[0])
        target = package + target
    parts = target.split(".")
    if parts[0] != "gaiacbp":  # a name of the module, else another package's (numpy, ...)
        obj = module
        for p in parts:
            if not hasattr(obj, p):
                return len(parts) > 1 and _import_path(parts)
            obj = getattr(obj, p)
        return True
    return _import_path(parts)


MODULES = _modules()


@pytest.mark.parametrize("name", MODULES)
def test_docstring_cross_references_resolve(name):
    module = importlib.import_module(name)
    broken = sorted({t for doc in _docstrings(module) for t in ROLE.findall(doc)
                     if not _resolve(t, module)})
    assert not broken, f"{name}: unresolved cross-references {broken}"


def test_the_check_finds_a_broken_reference():
    """The resolver rejects a path that does not exist, and accepts the forms used above."""
    mod = importlib.import_module("gaiacbp.yields.selection")
    assert not _resolve("gaiacbp.selection.expected_yield", mod)
    assert not _resolve("no_such_function", mod)
    assert not _resolve("gaiacbp.yields.selection.\n    no_such_function", mod)
    assert _resolve("gaiacbp.yields.selection.\n    expected_yield", mod)
    assert _resolve("gaiacbp.yields.selection.expected_yield", mod)
    assert _resolve("expected_yield", mod)
    assert _resolve(".selection.compress", mod)
