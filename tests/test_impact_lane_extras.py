"""The outputs the impact's closed-form lane kernels add to the forms' own
(``separation_rate``, :data:`docking.phases.impact.LANE_EXTRAS`): the same
bits as u+.n computed in numpy from the kernel's own u+ and the normal as
given, and ``separating`` of a long batch is the short batch's rule."""

from __future__ import annotations

import numpy as np
import pytest

import docking
from docking.engine import api as engine
from docking.phases import impact as _impact
from independent import impact as ind
from tests.conftest import needs_cc

pytestmark = pytest.mark.usefixtures("compiled_cache")


def _cases(n: int, friction: float) -> dict[str, np.ndarray]:
    d = ind.random_impacts(np.random.default_rng(77), n)
    # a normal not of unit length: the rate is u+.n with n as given
    d["normal"] = d["normal"] * np.random.default_rng(78).uniform(0.1, 10.0, (n, 1))
    d["friction"] = np.full(n, friction)
    return d


def _numpy_rate(u: np.ndarray, n: np.ndarray) -> np.ndarray:
    """((u0 n0 + u1 n1) + u2 n2), the kernel's order, in numpy."""
    return (u[:, 0] * n[:, 0] + u[:, 1] * n[:, 1]) + u[:, 2] * n[:, 2]


@needs_cc
@pytest.mark.parametrize("path", ["frictionless", "sticking"])
def test_kernel_separation_rate_is_u_plus_dot_n_bit_for_bit(path):
    n = engine.CLOSED_FORM_BLOCK + 3  # the padded last block included
    d = _cases(n, 0.0 if path == "frictionless" else np.inf)
    name = _impact.CLOSED_FORMS[path]
    args = {k: d[k] for k in (*_impact.COMMON, "normal", "restitution")}
    out, _ = engine.closed_form_checked(name, args, n, extras=_impact.LANE_EXTRAS[name])
    assert out["separation_rate"].shape == (n,)
    want = _numpy_rate(out["separation_velocity"], d["normal"])
    assert np.array_equal(out["separation_rate"], want)
    # without the names the extra output is not returned (written to a scratch)
    plain, _ = engine.closed_form_checked(name, args, n)
    assert "separation_rate" not in plain
    assert np.array_equal(plain["separation_velocity"], out["separation_velocity"])


@needs_cc
@pytest.mark.parametrize("friction", [0.0, np.inf])
def test_long_batch_separating_matches_its_cases_one_by_one(friction):
    n = engine.CLOSED_FORM_BLOCK + 1 + (600 if friction == np.inf else 0)
    d = _cases(n, friction)
    if friction == np.inf:  # the cases the sticking closed form takes: u_n1 < 0
        K = np.stack(
            [
                ind.collision_matrix(
                    *(d[x][k] for x in ("M", "I", "m", "i", "C", "main_point", "rendezvous_point"))
                )
                for k in range(n)
            ]
        )
        u = ind.batch_pre_contact_velocity(d)
        nh = d["normal"] / np.linalg.norm(d["normal"], axis=1, keepdims=True)
        kn = np.linalg.solve(K, nh[..., None])[..., 0]
        keep = np.einsum("nk,nk->n", kn, u) / np.einsum("nk,nk->n", kn, nh) < 0
        d = {k: a[keep] for k, a in d.items()}
        n = int(keep.sum())
        assert n >= engine.CLOSED_FORM_BLOCK
    main = docking.Vehicle(d["M"], d["I"], d["U0"], d["Lambda0"], name="main")
    rdv = docking.Vehicle(d["m"], d["i"], d["u0"], d["lambda0"], d["C"], name="rendezvous")
    kw = {k: d[k] for k in ("main_point", "rendezvous_point", "normal", "restitution", "friction")}
    res = docking.contact(main, rdv, model="impact", **kw)
    assert res.separating.dtype == bool and res.separating.shape == (n,)
    want = _numpy_rate(res.separation_velocity, d["normal"]) > 0
    assert np.array_equal(res.separating, want)
    for k in (0, n // 2, n - 1):  # one case at a time: the VM and the Python rule
        one = docking.contact(
            docking.Vehicle(d["M"][k], d["I"][k], d["U0"][k], d["Lambda0"][k], name="main"),
            docking.Vehicle(
                d["m"][k], d["i"][k], d["u0"][k], d["lambda0"][k], d["C"][k], name="rendezvous"
            ),
            model="impact",
            **{key: a[k] for key, a in kw.items()},
        )
        assert one.separating == bool(res.separating[k])


@needs_cc
def test_an_overflowing_sum_of_finite_numbers_is_flagged_and_then_accepted():
    # the kernels' finiteness test sums each case's numbers: finite numbers near
    # DBL_MAX overflow that sum, the kernel flags the case, and the caller's
    # field-by-field checks then accept it (finite) instead of refusing it
    from docking.engine import compiled as cc
    from docking.model import validate as v

    n = engine.CLOSED_FORM_BLOCK
    d = _cases(n, 0.0)
    velocity = d["U0"].copy()
    velocity[7] = [1e308, 1e308, 0.0]
    kernel = cc.lane_kernel("check_vehicle_lanes", flags=v.KERNEL_FLAGS)
    assert kernel(n, [d["M"], d["I"], velocity, d["Lambda0"]], [np.empty(1)]) == 7
    main = docking.Vehicle(d["M"], d["I"], velocity, d["Lambda0"], name="main")
    assert np.array_equal(main.velocity, velocity)


@needs_cc
def test_a_frictional_batch_names_the_case_that_does_not_approach():
    # from 32 cases the collision-matrix check of a frictional batch runs through
    # its lane kernel; the refusal still names the field and the case
    n = 40
    d = _cases(n, 0.3)
    d["normal"][17] *= -1.0  # now the points separate along it
    main = docking.Vehicle(d["M"], d["I"], d["U0"], d["Lambda0"], name="main")
    rdv = docking.Vehicle(d["m"], d["i"], d["u0"], d["lambda0"], d["C"], name="rendezvous")
    kw = {k: d[k] for k in ("main_point", "rendezvous_point", "normal", "restitution", "friction")}
    with pytest.raises(docking.InputError, match="batch sample 17: the contact points") as err:
        docking.contact(main, rdv, model="impact", **kw)
    assert err.value.field == "normal"
