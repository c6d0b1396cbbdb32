"""No runtime module uses another module's underscore names.

Walks the AST of every module of ``docking/``.  Package-private *modules*
(``docking.model.validate``, ``docking.engine.loader``, ``docking.engine.batch``,
``docking._generated``) may be imported by their siblings; what is forbidden
is an underscore-prefixed *attribute* of another module: ``from m import _x``,
or ``alias._x`` where ``alias`` names an imported module.
"""

from __future__ import annotations

import ast
from pathlib import Path

import docking

ROOT = Path(docking.__file__).resolve().parent


#: Standard-library names that are public API despite the underscore
#: (``os._exit``: the documented exit without interpreter clean-up).
DOCUMENTED = frozenset({"os._exit"})


def _private(name: str) -> bool:
    return name.startswith("_") and not (name.startswith("__") and name.endswith("__"))


def defined_private_names(tree: ast.AST) -> set[str]:
    """Underscore names a module defines (functions, classes, methods, assignments)."""
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            name = node.name
        elif isinstance(node, ast.Name) and isinstance(node.ctx, ast.Store):
            name = node.id
        elif isinstance(node, ast.Attribute) and isinstance(node.ctx, ast.Store):
            name = node.attr
        else:
            continue
        if _private(name):
            out.add(name)
    return out


def violations(source: str, filename: str, elsewhere: frozenset[str] = frozenset()) -> list[str]:
    """``elsewhere``: private names defined in the other modules; using one on an
    object (not ``self``/``cls``) that this module does not define is a violation
    (a private method of another module's class)."""
    tree = ast.parse(source, filename)
    own = defined_private_names(tree)
    modules: set[str] = set()  # local names bound to imported modules
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                modules.add(a.asname or a.name.split(".")[0])
        elif isinstance(node, ast.ImportFrom):
            mod = node.module or ""
            for a in node.names:
                full = f"{mod}.{a.name}"
                if _private(a.name) and not _is_private_module(full):
                    found.append(f"{filename}:{node.lineno}: from {mod} import {a.name}")
                elif _is_module(full):
                    modules.add(a.asname or a.name)
    for node in ast.walk(tree):
        if (
            isinstance(node, ast.Attribute)
            and _private(node.attr)
            and isinstance(node.value, ast.Name)
            and node.value.id in modules
            and f"{node.value.id}.{node.attr}" not in DOCUMENTED
        ):
            found.append(f"{filename}:{node.lineno}: {node.value.id}.{node.attr}")
        elif (
            isinstance(node, ast.Attribute)
            and _private(node.attr)
            and node.attr in elsewhere
            and node.attr not in own
            and not (isinstance(node.value, ast.Name) and node.value.id in ("self", "cls"))
        ):
            found.append(f"{filename}:{node.lineno}: .{node.attr} (defined in another module)")
    return sorted(set(found), key=lambda s: int(s.split(":")[1]))


def _is_module(dotted: str) -> bool:
    import importlib.util

    try:
        return importlib.util.find_spec(dotted) is not None
    except (ImportError, ValueError):
        return False


def _is_private_module(dotted: str) -> bool:
    """``docking.model.validate`` and the like: a module, imported whole."""
    return dotted.startswith("docking.") and _is_module(dotted)


def test_the_checker_sees_each_kind_of_violation():
    src = (
        "from docking.phases import maneuver as mv\n"
        "import docking.phases.profiles\n"
        "from docking.phases.maneuver import _opts\n"
        "from docking.model import validate as v\n"
        "x = mv._dynamics\n"
        "y = v.InputError\n"
        "z = v._array\n"
        "w = vehicle._batched()\n"
        "u = self._own\n"
    )
    got = violations(src, "t.py", frozenset({"_batched", "_own"}))
    assert got == [
        "t.py:3: from docking.phases.maneuver import _opts",
        "t.py:5: mv._dynamics",
        "t.py:7: v._array",
        "t.py:8: ._batched (defined in another module)",
    ]


def test_no_runtime_module_uses_another_modules_private_names():
    paths = [p for p in sorted(ROOT.rglob("*.py")) if "_generated" not in p.parts]
    trees = {p: ast.parse(p.read_text(), str(p)) for p in paths}
    defined = {p: defined_private_names(t) for p, t in trees.items()}
    found = []
    for path in paths:
        others = frozenset().union(*(d for q, d in defined.items() if q != path))
        found += violations(path.read_text(), str(path.relative_to(ROOT.parent)), others)
    assert not found, "private names used across modules:\n" + "\n".join(found)
