"""The coercion rule has no leaks (issue 25, item 12): buffers, bools nested
in arrays, non-string enum arguments and out-of-range solver options are
refused, naming the argument, before any computation."""

from __future__ import annotations

import numpy as np
import pytest

import docking
from docking.model.validate import real_array


@pytest.mark.parametrize(
    "value",
    [
        bytearray(b"abc"),
        memoryview(b"abc"),
        [bytearray(b"ab"), 1.0],
        [memoryview(b"a")],
        [np.array(True), 1.0],
        np.timedelta64(3, "s"),
        [np.timedelta64(3, "s")],
    ],
)
def test_buffers_bools_and_time_deltas_are_not_numbers(value):
    with pytest.raises(docking.InputError) as err:
        real_array(value, "main.velocity")
    assert err.value.field == "main.velocity"
    with pytest.raises(docking.InputError) as err:
        docking.Vehicle(mass=1.0, inertia=np.eye(3), velocity=value, name="main")
    assert err.value.field == "main.velocity"


def test_enum_arguments_must_be_strings():
    with pytest.raises(docking.InputError) as err:
        docking.inertia_tensor([1.0, 1.0, 1.0], convention=np.array(["tensor"]))
    assert err.value.field == "convention"
    with pytest.raises(docking.InputError) as err:
        docking.optimize("idss-3d", objective=["peak-torque"])
    assert err.value.field == "objective"


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"max_iter": -1}, "max_iter"),
        ({"max_iter": 2.5}, "max_iter"),
        ({"max_iter": True}, "max_iter"),
        ({"tol": -1.0}, "tol"),
        ({"tol": float("nan")}, "tol"),
        ({"tol": "1e-6"}, "tol"),
        ({"hessian": np.array(["exact"])}, "hessian"),
        ({"verbose": "yes"}, "verbose"),
    ],
)
def test_solver_options_are_checked_by_name(kwargs, field, capsys):
    with pytest.raises(docking.InputError) as err:
        docking.optimize("idss-3d", "peak-torque", **kwargs)
    assert err.value.field == field
    assert capsys.readouterr().out == ""  # no solver output: refused before the solve


@pytest.mark.parametrize("compiled", ["yes", 1, None, np.bool_(True)])
def test_compiled_is_true_false_or_cached(compiled):
    with pytest.raises(docking.InputError) as err:
        docking.sensitivity("paper-example-1", ["latch.V_T"], ["main.mass"], compiled=compiled)
    assert err.value.field == "compiled"
