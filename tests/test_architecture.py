"""The package's import graph follows its data flow (docs/architecture.md): no module imports from a
later stage, wherever the import statement stands (top of file or inside a function)."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "layoutopt"

#: Stage of each top-level module or subpackage of ``layoutopt``, in data-flow order. ``render``
#: draws surfaces, cages and (duck-typed) embeddings and overlays from their arrays, so it needs
#: no more than the layout stage (``camera`` chooses its views from arrays alone); ``formats``
#: writes polygon meshes from arrays, beside ``io``; ``cli`` is the top.
STAGES = {
    "__version__": 0,
    "errors": 0,
    "io": 0,
    "files": 0,
    "interrupt": 0,
    "lock": 0,
    "threads": 0,
    "_kernels": 0,
    "formats": 0,
    "camera": 0,
    "limits": 0,
    "surface": 1,
    "layout": 2,
    "render": 2,
    "embedding": 3,
    "overlay": 4,
    "start": 5,
    "energy": 6,
    "optimize": 7,
    "quads": 8,
    "correspond": 9,
    "cli": 10,
}


def stage_of(module: str) -> int:
    parts = module.split(".")
    assert parts[0] == "layoutopt", module
    if len(parts) == 1:
        raise AssertionError("import from the package root inside the package")
    if parts[1] not in STAGES:
        raise AssertionError(f"layoutopt.{parts[1]} has no stage in STAGES")
    return STAGES[parts[1]]


def imports_in(source: str, package: list[str]) -> list[tuple[int, str]]:
    """(line, absolute module) of every import of a ``layoutopt`` module in ``source``, a module
    of the package ``package`` (e.g. ``["layoutopt", "energy"]``, for relative imports)."""
    found = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            found += [(node.lineno, a.name) for a in node.names if a.name.startswith("layoutopt.")]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[: len(package) - node.level + 1]
                module = ".".join(base + ([node.module] if node.module else []))
            else:
                module = node.module or ""
            if module == "layoutopt":  # the root exports only __version__ to the package
                found += [(node.lineno, f"layoutopt.{a.name}") for a in node.names]
            elif module.startswith("layoutopt."):
                found.append((node.lineno, module))
    return found


def imports_of(path: Path) -> list[tuple[int, str]]:
    return imports_in(path.read_text(), list(path.relative_to(PACKAGE.parent).parts[:-1]))


SOURCES = sorted(p for p in PACKAGE.rglob("*.py") if p.name != "__init__.py" or p.parent != PACKAGE)


@pytest.mark.parametrize("path", SOURCES, ids=lambda p: str(p.relative_to(PACKAGE)))
def test_no_import_from_a_later_stage(path):
    own = stage_of("layoutopt." + ".".join(path.relative_to(PACKAGE).with_suffix("").parts))
    late = [
        f"line {line}: {module}"
        for line, module in imports_of(path)
        if stage_of(module) > own and module.split(".")[1] != "errors"
    ]
    assert not late, f"{path.relative_to(PACKAGE)} imports from a later stage: {late}"


def test_every_subpackage_has_a_stage():
    names = {p.stem for p in PACKAGE.glob("*.py") if p.stem != "__init__"}
    names |= {p.name for p in PACKAGE.iterdir() if (p / "__init__.py").is_file()}
    assert names <= set(STAGES), sorted(names - set(STAGES))


def test_the_checker_sees_late_imports_of_every_form():
    # what an energy module must not do, in the three spellings of an import
    src = (
        "from layoutopt.optimize.optimizer import Optimizer\n"
        "def f():\n    from ..optimize import run\n"
        "import layoutopt.quads\n"
    )
    found = imports_in(src, ["layoutopt", "energy"])
    assert {m for _, m in found} == {
        "layoutopt.optimize.optimizer",
        "layoutopt.optimize",
        "layoutopt.quads",
    }
    assert all(stage_of(m) > STAGES["energy"] for _, m in found)


PACKAGES = sorted(p.parent for p in PACKAGE.rglob("__init__.py"))


@pytest.mark.parametrize("package", PACKAGES, ids=lambda p: str(p.relative_to(PACKAGE.parent)))
def test_no_package_attribute_shadows_a_module(package):
    """``layoutopt.energy.distortion`` must be the module, not a function the package exports
    under the module's name (which hides the module from ``import ... as`` and from docs)."""
    import importlib

    name = ".".join(package.relative_to(PACKAGE.parent).parts)
    pkg = importlib.import_module(name)
    modules = {p.stem for p in package.glob("*.py") if p.stem != "__init__"}
    modules |= {p.parent.name for p in package.glob("*/__init__.py")}
    shadowed = sorted(
        m
        for m in modules
        if m in vars(pkg) and getattr(vars(pkg)[m], "__name__", None) != f"{name}.{m}"
    )
    assert not shadowed, f"{name} exports {shadowed} under the name of its own module(s)"
