"""Batched evaluation: 10^5 cases in one call give the per-case numbers."""

from __future__ import annotations

import numpy as np
import pytest

from docking import InputError, Vehicle, contact
from docking.engine.batch import BLOCK, CHUNK, _pieces
from docking.engine.loader import load
from tests.test_contact_random import MODELS, call, random_cases

N_BIG = 100_000


@pytest.fixture(scope="module")
def big():
    return random_cases(N_BIG, seed=424242)


@pytest.mark.parametrize("model", MODELS)
def test_batch_of_1e5_equals_per_case_calls(big, model):
    r = call(big, model)
    for name, value in r.to_dict().items():
        assert np.asarray(value).shape[0] == N_BIG, name
    rng = np.random.default_rng(5)
    # Spread over the whole batch, including the last cases (the remainder pieces).
    picks = np.unique(
        np.concatenate([rng.choice(N_BIG, 200, replace=False), [0, 1, N_BIG - 17, N_BIG - 1]])
    )
    for k in picks:
        one = call(big, model, int(k))
        for name, value in one.to_dict().items():
            np.testing.assert_array_equal(
                np.asarray(value), getattr(r, name)[k], err_msg=f"{name}[{k}]"
            )


@pytest.mark.parametrize("n", [1, CHUNK - 1, CHUNK, CHUNK * BLOCK + 3 * CHUNK + 5])
def test_pieces_cover_the_batch(n):
    fn = load("contact_prescribed").function
    assert sum(cases for _, cases in _pieces(fn, n)) == n


@pytest.mark.parametrize("model", MODELS)
def test_unbatched_arguments_broadcast(model):
    d = random_cases(37, seed=3)
    # One main vehicle, one contact geometry and relative rate for all cases.
    shared = {key: d[key][0] for key in ("M", "I", "U0", "Lambda0", "main_point", "nu0")}
    full = dict(d)
    for key, value in shared.items():
        full[key] = np.broadcast_to(value, d[key].shape).copy()
    mixed = {**d, **shared}
    a, b = call(full, model), call(mixed, model)
    for name, value in a.to_dict().items():
        np.testing.assert_array_equal(np.asarray(value), getattr(b, name), err_msg=name)


def test_unbatched_call_gives_unbatched_shapes():
    d = random_cases(1, seed=4)
    r = call({k: v[0] for k, v in d.items()}, "prescribed")
    assert r.V0.shape == (3,) and type(r.energy_loss) is float and r.H0c.shape == (3,)
    r1 = call(d, "prescribed")
    assert r1.V0.shape == (1, 3) and r1.energy_loss.shape == (1,)
    np.testing.assert_array_equal(r1.V0[0], r.V0)


def _vehicles(d):
    main = Vehicle(d["M"], d["I"], d["U0"], d["Lambda0"], name="main")
    rdv = Vehicle(d["m"], d["i"], d["u0"], d["lambda0"], d["C"], name="rendezvous")
    return main, rdv


def test_mismatched_batch_lengths_name_the_field():
    d = random_cases(10, seed=6)
    with pytest.raises(InputError) as err:
        Vehicle(d["M"], d["I"], d["U0"][:7], name="main")
    assert err.value.field == "main.velocity"
    assert str(err.value).startswith("main.velocity:")
    main, rdv = _vehicles(d)
    short = random_cases(9, seed=7)
    with pytest.raises(InputError) as err:
        contact(
            main,
            rdv,
            main_point=short["main_point"],
            rendezvous_point=d["rendezvous_point"],
            relative_velocity=d["qdot_c"],
            relative_angular_velocity=d["nu0"],
        )
    assert err.value.field == "main_point"
    other, _ = _vehicles(short)
    with pytest.raises(InputError) as err:
        contact(
            other,
            rdv,
            main_point=d["main_point"],
            rendezvous_point=d["rendezvous_point"],
            relative_velocity=d["qdot_c"],
            relative_angular_velocity=d["nu0"],
        )
    assert err.value.field.startswith("rendezvous.")
    with pytest.raises(InputError) as err:
        contact(
            main,
            rdv,
            main_point=d["main_point"],
            rendezvous_point=d["rendezvous_point"],
            relative_velocity=d["qdot_c"],
            relative_angular_velocity=short["nu0"],
        )
    assert err.value.field == "relative_angular_velocity"


def test_empty_batch_is_rejected():
    d = random_cases(3, seed=8)
    with pytest.raises(InputError, match="empty batch"):
        Vehicle(d["M"][:0], d["I"][:0], name="main")
