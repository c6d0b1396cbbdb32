"""Dispersions: counter-based sampling, physical mass properties, input errors."""

from __future__ import annotations

import math

import numpy as np
import pytest

from docking.io.scenario import Scenario, builtin_dict
from docking.model.validate import InputError as IE
from docking.studies import dispersions as ds


def scenario() -> Scenario:
    return Scenario.from_dict(builtin_dict("idss-3d"))


TABLE = {
    "rendezvous.velocity": {"distribution": "normal", "sigma": [0.01, 0.005, 0.002]},
    "rendezvous.angular_velocity": {
        "distribution": "uniform",
        "low": [-0.01, 0.0, 0.001],
        "high": [0.01, 0.002, 0.003],
    },
    "rendezvous.attitude": {"distribution": "rotation", "max_angle": 0.05},
    "main": {"mass": {"distribution": "uniform", "low": 58000.0, "high": 62000.0}},
}


def test_philox_known_answers():
    # Random123's published known-answer vectors for philox4x32-10
    cases = [
        ([0, 0, 0, 0], (0, 0), [0x6627E8D5, 0xE169C58D, 0xBC57AC4C, 0x9B00DBD8]),
        (
            [0xFFFFFFFF] * 4,
            (0xFFFFFFFF, 0xFFFFFFFF),
            [0x408F276D, 0x41C83B0E, 0xA20BC7C6, 0x6D5451FD],
        ),
        (
            [0x243F6A88, 0x85A308D3, 0x13198A2E, 0x03707344],
            (0xA4093822, 0x299F31D0),
            [0xD16CFE09, 0x94FDCCEB, 0x5001E420, 0x24126EA1],
        ),
    ]
    for ctr, key, want in cases:
        got = ds.philox4x32(np.array([ctr], dtype=np.uint32), key)[0]
        assert got.tolist() == want


def test_samples_depend_only_on_seed_and_index():
    d = ds.parse(TABLE, scenario())
    full = ds.sample(d, 11, np.arange(500))
    rng = np.random.default_rng(0)
    pick = rng.permutation(500)[:97]
    part = ds.sample(d, 11, pick)
    for k in full.columns:
        assert np.array_equal(full.columns[k][pick], part.columns[k])
    for k in full.values:
        assert np.array_equal(full.values[k][pick], part.values[k])
    other = ds.sample(d, 12, np.arange(500))
    assert not np.array_equal(
        other.columns["rendezvous.velocity.x"], full.columns["rendezvous.velocity.x"]
    )
    # adding a dispersion leaves the others' draws alone (own counter stream per key)
    more = ds.parse(
        {**TABLE, "main.velocity": {"distribution": "normal", "sigma": 0.1}}, scenario()
    )
    again = ds.sample(more, 11, np.arange(500))
    for k in full.columns:
        assert np.array_equal(full.columns[k], again.columns[k])


def test_distributions_statistics():
    sc = scenario()
    d = ds.parse(TABLE, sc)
    n = 40000
    s = ds.sample(d, 5, np.arange(n))
    v = s.values["rendezvous.velocity"]
    sigma = np.array([0.01, 0.005, 0.002])
    assert np.all(np.abs(v.mean(axis=0) - sc.rendezvous.velocity) < 5 * sigma / math.sqrt(n))
    assert np.allclose(v.std(axis=0), sigma, rtol=0.03)
    # standardised fourth moment of a normal is 3
    z = (v - v.mean(axis=0)) / v.std(axis=0)
    assert np.allclose((z**4).mean(axis=0), 3.0, atol=0.15)
    w = s.values["rendezvous.angular_velocity"]
    lo, hi = np.array([-0.01, 0.0, 0.001]), np.array([0.01, 0.002, 0.003])
    assert np.all(w >= lo) and np.all(w <= hi)
    assert np.allclose(w.mean(axis=0), (lo + hi) / 2, atol=5 * (hi - lo) / math.sqrt(12 * n))
    M = s.values["main.mass"]
    assert M.min() >= 58000 and M.max() <= 62000
    # attitudes: proper rotations within max_angle of the nominal, angle uniform in [0, max]
    C = s.values["rendezvous.attitude"]
    assert np.allclose(C @ np.swapaxes(C, 1, 2), np.eye(3), atol=1e-12)
    assert np.allclose(np.linalg.det(C), 1.0, atol=1e-12)
    R = C @ sc.rendezvous.attitude.T
    angle = np.arccos(np.clip((np.trace(R, axis1=1, axis2=2) - 1) / 2, -1, 1))
    assert angle.max() <= 0.05 + 1e-9
    assert np.allclose(angle, s.columns["rendezvous.attitude.rotation.angle"], atol=1e-7)
    assert abs(angle.mean() - 0.025) < 5 * 0.05 / math.sqrt(12 * n)
    # axis isotropic: the mean rotation vector vanishes
    rv = np.column_stack([s.columns[f"rendezvous.attitude.rotation.{a}"] for a in "xyz"])
    assert np.all(np.abs(rv.mean(axis=0)) < 5 * 0.03 / math.sqrt(n))


@pytest.mark.parametrize("key", ["main.inertia", "rendezvous.inertia"])
def test_inertia_spd_and_triangle_in_every_sample(key):
    # nearly flat bodies (I1 + I2 just above I3): dispersion must clip often
    d = builtin_dict("idss-3d")
    d["main"]["inertia"] = {
        "moments": [4.0e5, 7.0e5, 1.05e6],
        "products": [2e4, -1e4, 5e3],
        "convention": "tensor",
    }
    d["rendezvous"]["inertia"] = {
        "moments": [1.0e4, 1.2e4, 2.1e4],
        "products": [300, 0, -200],
        "convention": "tensor",
    }
    sc = Scenario.from_dict(d)
    nominal = sc.main.inertia if key == "main.inertia" else sc.rendezvous.inertia
    w0 = np.linalg.eigvalsh(nominal)
    # large sigma on the smallest moments: many samples need the triangle clip
    table = {key: {"distribution": "normal", "sigma": list(0.05 * w0), "max_angle": 0.1}}
    d = ds.parse(table, sc)
    n = 20000
    s = ds.sample(d, 1, np.arange(n))
    J = s.values[key]
    assert np.array_equal(J, np.swapaxes(J, 1, 2))
    lam = np.linalg.eigvalsh(J)
    assert np.all(lam[:, 0] > 0)
    assert np.all(lam[:, 0] + lam[:, 1] >= lam[:, 2] * (1 - 1e-12))
    moments = np.column_stack([s.columns[f"{key}.moment{j}"] for j in (1, 2, 3)])
    clipped = np.isclose(moments.max(axis=1), moments.sum(axis=1) - moments.max(axis=1), rtol=1e-15)
    assert clipped.mean() > 0.05  # the clip was exercised
    ds.check_physical(J, key)  # the runtime's own validation agrees
    # principal moments are preserved by the rotation of the axes
    assert np.allclose(np.sort(lam, axis=1), np.sort(moments, axis=1), rtol=1e-12)
    # uniform on the moments, and rotation only
    for spec in (
        {"distribution": "uniform", "low": list(0.9 * w0), "high": list(1.1 * w0)},
        {"distribution": "rotation", "max_angle": 0.2},
    ):
        J = ds.sample(ds.parse({key: spec}, sc), 2, np.arange(2000)).values[key]
        ds.check_physical(J, key)


@pytest.mark.parametrize(
    "table, field",
    [
        ({"main.colour": {"distribution": "normal", "sigma": 1}}, "dispersions.main.colour"),
        (
            {"main.mass": {"distribution": "gamma", "sigma": 1}},
            "dispersions.main.mass.distribution",
        ),
        ({"main.mass": {"distribution": "normal"}}, "dispersions.main.mass.sigma"),
        ({"main.mass": {"distribution": "normal", "sigma": -1}}, "dispersions.main.mass.sigma"),
        (
            {"main.velocity": {"distribution": "normal", "sigma": [1, 2]}},
            "dispersions.main.velocity.sigma",
        ),
        (
            {"main.velocity": {"distribution": "uniform", "low": 1, "high": 0}},
            "dispersions.main.velocity.high",
        ),
        (
            {"main.velocity": {"distribution": "normal", "sigma": 1, "max_angle": 0.1}},
            "dispersions.main.velocity.max_angle",
        ),
        (
            {"rendezvous.attitude": {"distribution": "normal", "sigma": 1}},
            "dispersions.rendezvous.attitude.distribution",
        ),
        (
            {"rendezvous.attitude": {"distribution": "rotation", "max_angle": 4.0}},
            "dispersions.rendezvous.attitude.max_angle",
        ),
        (
            {"contact.relative_velocity": {"distribution": "normal", "sigma": 0.01}},
            "dispersions.contact.relative_velocity",
        ),
        ({"main.mass": 3.0}, "dispersions.main.mass"),
    ],
)
def test_bad_tables_name_the_key(table, field):
    with pytest.raises(IE) as exc:
        ds.parse(table, scenario())
    assert exc.value.field == field
    assert str(exc.value).startswith(field)


def test_latch_and_maneuver_keys_need_their_sections():
    d = builtin_dict("idss-3d")
    del d["latch"]
    sc = Scenario.from_dict(d)
    with pytest.raises(IE, match="no \\[latch\\]") as exc:
        ds.parse({"latch.main_point": {"distribution": "normal", "sigma": 0.1}}, sc)
    assert exc.value.field == "dispersions.latch.main_point"


def test_non_positive_sample_is_an_error_naming_key_and_sample():
    d = ds.parse({"main.mass": {"distribution": "normal", "sigma": 30000.0}}, scenario())
    with pytest.raises(IE, match=r"dispersions\.main\.mass: sample \d+ gives"):
        ds.sample(d, 0, np.arange(1000))
