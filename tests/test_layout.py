"""The runtime's structure: no import circle (function-level imports
included), and no module too long to read.

The graph is read from the source (AST), not from ``sys.modules``: an
import inside a function counts as much as one at the top.
"""

from __future__ import annotations

import ast
import importlib.util
from pathlib import Path

import docking

ROOT = Path(docking.__file__).resolve().parent
#: A runtime module longer than this is split by what it does.
MAX_LINES = 700


def module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def runtime_modules() -> dict[str, Path]:
    return {module_name(p): p for p in sorted(ROOT.rglob("*.py")) if "_generated" not in p.parts}


def _is_module(dotted: str, known: dict[str, Path]) -> bool:
    if dotted in known:
        return True
    try:
        return importlib.util.find_spec(dotted) is not None
    except (ImportError, ValueError):
        return False


def imports(name: str, path: Path, known: dict[str, Path]) -> set[str]:
    """The ``docking`` modules that ``name`` imports, anywhere in its body.

    ``from docking.pkg import mod`` is an edge to ``docking.pkg.mod`` when that
    is a module (and not to the package ``docking.pkg``, whose ``__init__`` the
    import runs too: that edge is added as well, unless ``name`` lies inside
    the package, which is then already initialising)."""
    tree = ast.parse(path.read_text(), str(path))
    is_pkg = path.name == "__init__.py"
    out: set[str] = set()

    def add_package_chain(dotted: str) -> None:
        parts = dotted.split(".")
        for i in range(1, len(parts) + 1):
            pkg = ".".join(parts[:i])
            if pkg in known and not (name == pkg or name.startswith(pkg + ".")):
                out.add(pkg)

    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                if a.name.split(".")[0] == "docking":
                    add_package_chain(a.name)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = name.split(".") if is_pkg else name.split(".")[:-1]
                base = base[: len(base) - node.level + 1]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            if mod.split(".")[0] != "docking":
                continue
            add_package_chain(mod)
            for a in node.names:
                full = f"{mod}.{a.name}"
                if _is_module(full, known):
                    add_package_chain(full)
    out.discard(name)
    return out


def graph() -> dict[str, set[str]]:
    known = runtime_modules()
    return {n: imports(n, p, known) & set(known) for n, p in known.items()}


def circles(g: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components with more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    found: list[list[str]] = []
    counter = [0]

    def visit(v: str) -> None:
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in sorted(g.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                found.append(sorted(comp))

    for v in sorted(g):
        if v not in index:
            visit(v)
    return found


def test_the_circle_finder_sees_a_function_level_circle():
    g = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}
    assert circles(g) == [["a", "b", "c"]]
    assert circles({"a": {"b"}, "b": set()}) == []


def test_the_import_reader_counts_imports_inside_functions(tmp_path):
    src = tmp_path / "m.py"
    src.write_text(
        "def f():\n    from docking.phases import contact\n"
        "import docking.model.validate\nfrom docking.engine import loader as _l\n"
    )
    known = runtime_modules()
    got = imports("docking.x", src, known)
    assert {"docking.phases.contact", "docking.model.validate", "docking.engine.loader"} <= got
    # importing a subpackage's module runs the package's __init__ too
    assert {"docking.phases", "docking.model", "docking.engine"} <= got


def test_no_import_circle_in_the_runtime():
    found = circles(graph())
    assert not found, "import circles:\n" + "\n".join(" <-> ".join(c) for c in found)


def test_no_runtime_module_is_too_long():
    long = {
        module_name(p): n
        for p in runtime_modules().values()
        if (n := len(p.read_text().splitlines())) > MAX_LINES
    }
    assert not long, f"modules over {MAX_LINES} lines: {long}"


def test_subpackages_say_the_architecture():
    # every runtime module lives in a subpackage that names its layer
    top = {p.name for p in ROOT.glob("*.py")}
    assert top <= {"__init__.py", "__main__.py", "version.py"}, top
    for pkg in ("model", "phases", "engine", "studies", "io"):
        doc = ast.get_docstring(ast.parse((ROOT / pkg / "__init__.py").read_text()))
        assert doc, f"docking.{pkg} has no docstring saying what it holds"
