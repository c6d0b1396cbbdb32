"""Registry of derivations: each emitted function is registered exactly once.

A derivation is a plain function returning a :class:`~derive.closed_form.ClosedForm`;
its registered name is the emitted function's name and says what it returns.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable

from derive.closed_form import ClosedForm

#: Modules whose import registers derivations, in emission order.
MODULES: tuple[str, ...] = (
    "derive.contact",
    "derive.impact",
    "derive.maneuver",
    "derive.latch",
    "derive.frames",
    "derive.compliant",
    "derive.compliant_restitution",
    "derive.mechanism",
)

_REGISTRY: dict[str, Callable[[], ClosedForm]] = {}


def register(name: str) -> Callable[[Callable[[], ClosedForm]], Callable[[], ClosedForm]]:
    def deco(fn: Callable[[], ClosedForm]) -> Callable[[], ClosedForm]:
        if name in _REGISTRY and _REGISTRY[name] is not fn:
            raise ValueError(f"derivation {name!r} registered twice")
        _REGISTRY[name] = fn
        return fn

    return deco


def derivations() -> dict[str, Callable[[], ClosedForm]]:
    """All registered derivations, sorted by name."""
    for mod in MODULES:
        importlib.import_module(mod)
    return dict(sorted(_REGISTRY.items()))
