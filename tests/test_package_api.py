"""Every package states its public API: its ``__init__.py`` has a docstring naming its modules
and saying what its public API is (or an ``__all__``), what it re-exports from our modules is
listed in ``__all__`` (and exists), and one that says it imports nothing itself imports
nothing."""

from __future__ import annotations

import ast
import importlib
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("engine", "events", "devices", "simulators", "brushgraph", "clients", "bench")
FIRST_PARTY = PACKAGES + ("tests",)
INITS = sorted(
    p
    for package in PACKAGES
    for p in (ROOT / package).rglob("__init__.py")
    if "node_modules" not in p.parts
)


def _name(path: Path) -> str:
    return ".".join(path.parent.relative_to(ROOT).parts)


def _defines_all(tree: ast.Module) -> bool:
    """Whether the module assigns ``__all__`` at its top level (alone or among other names)."""
    for node in tree.body:
        if isinstance(node, ast.Assign):
            for target in node.targets:
                names = target.elts if isinstance(target, ast.Tuple) else [target]
                if any(isinstance(n, ast.Name) and n.id == "__all__" for n in names):
                    return True
    return False


def _public_modules(init: Path) -> list[str]:
    """The importable, not private, modules and subpackages beside ``init``."""
    folder = init.parent
    names = [p.stem for p in folder.glob("*.py") if p.stem != "__init__"]
    names += [p.name for p in folder.iterdir() if (p / "__init__.py").is_file()]
    return sorted(n for n in names if n.isidentifier() and not n.startswith("_"))


#: bench holds scripts run with ``python -m``, not a library: it has no API to state
LIBRARY_INITS = [p for p in INITS if _name(p).split(".")[0] != "bench"]
#: packages that do not yet do what a test asks; each entry fails the test's strict xfail
#: once fixed, so the list only shrinks
API_NOT_STATED: set[str] = set()
MODULES_NOT_NAMED: set[str] = set()


def _with_gaps(paths: list[Path], gaps: set[str], reason: str) -> list:
    return [
        pytest.param(p, id=_name(p), marks=pytest.mark.xfail(strict=True, reason=reason))
        if _name(p) in gaps
        else pytest.param(p, id=_name(p))
        for p in paths
    ]


def _all_of(tree: ast.Module, package: str) -> list[str] | None:
    for node in tree.body:
        if isinstance(node, ast.Assign) and any(
            isinstance(t, ast.Name) and t.id == "__all__" for t in node.targets
        ):
            try:
                return list(ast.literal_eval(node.value))
            except ValueError:  # built by an expression: ask the package itself
                return list(importlib.import_module(package).__all__)
    return None


def _re_exported(tree: ast.Module, package: str) -> set[str]:
    """Names the ``__init__`` imports at module level from our own modules."""
    names = set()
    for node in tree.body:
        if isinstance(node, ast.ImportFrom) and (
            node.level or (node.module or "").split(".")[0] in FIRST_PARTY
        ):
            names.update(alias.asname or alias.name for alias in node.names)
    return names


def test_every_package_is_found():
    assert {"devices", "devices.ordering", "simulators", "events", "clients.python"} <= {
        _name(p) for p in INITS
    }


@pytest.mark.parametrize("path", INITS, ids=_name)
def test_the_package_docstring_says_what_it_holds(path):
    doc = ast.get_docstring(ast.parse(path.read_text()))
    assert doc and len(doc.split()) >= 8, f"{path.relative_to(ROOT)} has no docstring"


@pytest.mark.parametrize("path", INITS, ids=_name)
def test_what_a_package_re_exports_is_in_its_all(path):
    tree = ast.parse(path.read_text())
    exported = _re_exported(tree, _name(path))
    listed = _all_of(tree, _name(path))
    if not exported:
        return
    assert listed is not None, f"{path.relative_to(ROOT)} re-exports {sorted(exported)}: no __all__"
    assert exported <= set(listed) | {"annotations"}, sorted(exported - set(listed))


@pytest.mark.parametrize(
    "path", _with_gaps(LIBRARY_INITS, API_NOT_STATED, "its docstring states no public API")
)
def test_the_package_states_its_public_api(path):
    tree = ast.parse(path.read_text())
    doc = " ".join((ast.get_docstring(tree) or "").split()).lower()
    if not _public_modules(path) and not _defines_all(tree):
        return  # a folder of data or of scripts another tool runs: no API
    assert _defines_all(tree) or "public api" in doc, (
        f"{path.relative_to(ROOT)}: neither an __all__ nor a 'Public API' line in its docstring"
    )


@pytest.mark.parametrize(
    "path", _with_gaps(LIBRARY_INITS, MODULES_NOT_NAMED, "its docstring misses modules")
)
def test_the_package_docstring_names_its_modules(path):
    doc = ast.get_docstring(ast.parse(path.read_text())) or ""
    missing = [m for m in _public_modules(path) if not re.search(rf"\b{m}\b", doc)]
    assert not missing, f"{path.relative_to(ROOT)}'s docstring does not name {missing}"


@pytest.mark.parametrize(
    "package", [_name(p) for p in INITS if _defines_all(ast.parse(p.read_text()))]
)
def test_the_names_in_all_exist(package):
    module = importlib.import_module(package)
    for name in getattr(module, "__all__", ()):
        assert hasattr(module, name), f"{package}.__all__ names {name}, which it lacks"


@pytest.mark.parametrize("path", INITS, ids=_name)
def test_a_package_that_says_it_imports_nothing_imports_nothing(path):
    tree = ast.parse(path.read_text())
    doc = " ".join((ast.get_docstring(tree) or "").split())
    if "imports nothing itself" not in doc:
        return
    imports = [n for n in ast.walk(tree) if isinstance(n, (ast.Import, ast.ImportFrom))]
    assert not imports, f"{path.relative_to(ROOT)} says it imports nothing"


def test_a_module_missing_from_the_docstring_is_seen(tmp_path):
    init = tmp_path / "pkg" / "__init__.py"
    init.parent.mkdir()
    init.write_text('"""The package: :mod:`pkg.named`."""\n')
    for name in ("named", "unnamed", "_private", "0001_revision"):
        (init.parent / f"{name}.py").write_text("")
    assert _public_modules(init) == ["named", "unnamed"]
    assert _defines_all(ast.parse("a, __all__ = f()\n"))
    assert not _defines_all(ast.parse("x = ['__all__']\n"))


def test_a_re_export_missing_from_all_is_seen():
    tree = ast.parse(
        '"""Doc."""\nfrom engine.errors import InputError\nimport numpy\n__all__ = []\n'
    )
    assert _re_exported(tree, "pkg") == {"InputError"}
    assert _all_of(tree, "pkg") == []
