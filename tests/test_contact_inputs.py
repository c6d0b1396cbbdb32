"""Bad input raises a ValueError (InputError) whose message names the argument."""

from __future__ import annotations

import numpy as np
import pytest

from docking import InputError, Vehicle, contact, inertia_tensor
from tests.conftest import HAVE_CC, needs_cc

I_GOOD = np.array([[3.0, -0.2, 0.1], [-0.2, 4.0, 0.3], [0.1, 0.3, 5.0]])
NU = [0.0, 0.0, 0.01]


def rot_z(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def raises(field: str, fn, *args, **kwargs) -> InputError:
    with pytest.raises(ValueError) as info:
        fn(*args, **kwargs)
    err = info.value
    assert isinstance(err, InputError)
    assert err.field == field, str(err)
    assert str(err).startswith(f"{field}:")
    return err


def main_vehicle(**kw) -> Vehicle:
    return Vehicle(**{"mass": 1000.0, "inertia": I_GOOD, "name": "main", **kw})


def rdv_vehicle(**kw) -> Vehicle:
    return Vehicle(
        **{"mass": 200.0, "inertia": I_GOOD / 5, "attitude": rot_z(0.3), "name": "rendezvous", **kw}
    )


def contact_args(**kw) -> dict:
    return {
        "main_point": [1.0, 2.0, 0.5],
        "rendezvous_point": [-0.5, 0.0, 1.0],
        "relative_velocity": [0.0, 0.1, 0.0],
        "relative_angular_velocity": NU,
        **kw,
    }


def test_good_inputs_pass():
    r = contact(main_vehicle(), rdv_vehicle(), **contact_args())
    assert np.all(np.isfinite(r.V0))


# --------------------------------------------------------------------------
# Masses


@pytest.mark.parametrize("mass", [0.0, -1.0, [1.0, -2.0, 3.0], [1.0, 0.0]])
def test_non_positive_mass(mass):
    err = raises("main.mass", main_vehicle, mass=mass)
    assert "positive" in str(err)


@pytest.mark.parametrize("mass", [np.nan, np.inf, -np.inf, [1.0, np.nan]])
def test_non_finite_mass(mass):
    raises("main.mass", main_vehicle, mass=mass)


@pytest.mark.parametrize("mass", ["heavy", None, 1 + 2j, [[1.0]], np.ones((2, 1))])
def test_mass_of_the_wrong_kind_or_shape(mass):
    raises("main.mass", main_vehicle, mass=mass)


# --------------------------------------------------------------------------
# Inertia tensors


def test_inertia_not_symmetric():
    bad = I_GOOD.copy()
    bad[0, 1] += 1e-3
    err = raises("rendezvous.inertia", rdv_vehicle, inertia=bad)
    assert "symmetric" in str(err)


def test_inertia_symmetric_within_tolerance_is_accepted():
    almost = I_GOOD.copy()
    almost[0, 1] += 1e-12
    rdv_vehicle(inertia=almost)


@pytest.mark.parametrize(
    "moments", [(1.0, 2.0, -0.5), (0.0, 1.0, 1.0), (-1.0, -1.0, -1.0), (1e-3, 2.0, -1e-9)]
)
def test_inertia_not_positive_definite(moments):
    q = rot_z(0.7) @ np.array(
        [[1.0, 0, 0], [0, np.cos(0.4), -np.sin(0.4)], [0, np.sin(0.4), np.cos(0.4)]]
    )
    err = raises("main.inertia", main_vehicle, inertia=q @ np.diag(moments) @ q.T)
    assert "positive-definite" in str(err)


@pytest.mark.parametrize("moments", [(1.0, 1.0, 2.5), (1.0, 4.0, 1.0), (0.1, 0.2, 0.31)])
def test_inertia_breaking_the_triangle_inequality(moments):
    q = rot_z(1.1)
    err = raises("main.inertia", main_vehicle, inertia=q @ np.diag(moments) @ q.T)
    assert "triangle" in str(err)


def test_flat_body_on_the_triangle_boundary_is_accepted():
    """A thin plate has I3 = I1 + I2 exactly: a real rigid body."""
    pts = np.array([[1.0, 0.5, 0.0], [-1.0, 0.2, 0.0], [0.3, -1.0, 0.0], [0.0, 0.4, 0.0]])
    masses = np.array([1.0, 2.0, 1.5, 0.5])
    main_vehicle(inertia=point_mass_tensor(masses, pts - masses @ pts / masses.sum()))


def test_batched_inertia_reports_a_bad_case():
    good = np.broadcast_to(I_GOOD, (5, 3, 3)).copy()
    good[3] = np.diag([1.0, 1.0, 3.0])
    raises("main.inertia", main_vehicle, inertia=good, mass=np.ones(5))


# --------------------------------------------------------------------------
# Attitudes


@pytest.mark.parametrize(
    "attitude, words",
    [
        (2 * np.eye(3), "orthonormal"),
        (rot_z(0.3) + 1e-8 * np.eye(3), "orthonormal"),
        (np.diag([1.0, 1.0, -1.0]), "det"),
        (rot_z(0.3) @ np.diag([-1.0, 1.0, 1.0]), "det"),
        (np.ones((3, 3)), "orthonormal"),
    ],
)
def test_attitude_not_a_proper_rotation(attitude, words):
    err = raises("rendezvous.attitude", rdv_vehicle, attitude=attitude)
    assert words in str(err)


def test_attitude_within_1e_9_is_accepted():
    rdv_vehicle(attitude=rot_z(0.3) + 1e-11 * np.ones((3, 3)))


def test_main_vehicle_attitude_must_be_identity():
    main = main_vehicle(attitude=rot_z(0.2))
    raises("main.attitude", contact, main, rdv_vehicle(), **contact_args())


# --------------------------------------------------------------------------
# Shapes, NaN and inf anywhere


@pytest.mark.parametrize("field", ["velocity", "angular_velocity"])
@pytest.mark.parametrize("value", [[1.0, 2.0], [1.0, 2.0, 3.0, 4.0], 1.0, np.ones((2, 2, 3))])
def test_vehicle_vectors_of_the_wrong_shape(field, value):
    raises(f"main.{field}", main_vehicle, **{field: value})


@pytest.mark.parametrize("value", [np.eye(2), np.ones(9), np.ones((2, 3, 3, 3))])
def test_inertia_of_the_wrong_shape(value):
    raises("main.inertia", main_vehicle, inertia=value)


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
@pytest.mark.parametrize("field", ["velocity", "angular_velocity", "inertia", "attitude"])
def test_vehicle_nan_or_inf(field, bad):
    value = {
        "velocity": np.zeros(3),
        "angular_velocity": np.zeros(3),
        "inertia": I_GOOD / 5,
        "attitude": rot_z(0.3),
    }[field].copy()
    value.flat[1] = bad
    err = raises(f"rendezvous.{field}", rdv_vehicle, **{field: value})
    assert "NaN or inf" in str(err)


@pytest.mark.parametrize(
    "arg", ["main_point", "rendezvous_point", "relative_velocity", "relative_angular_velocity"]
)
@pytest.mark.parametrize(
    "value", [[1.0, 2.0], [[1.0, 2.0]], [0.0, np.nan, 0.0], [np.inf, 0.0, 0.0], "up"]
)
def test_contact_vectors(arg, value):
    raises(arg, contact, main_vehicle(), rdv_vehicle(), **contact_args(**{arg: value}))


# --------------------------------------------------------------------------
# Model and arguments


def test_relative_angular_velocity_not_allowed_for_torque_free():
    err = raises(
        "relative_angular_velocity",
        contact,
        main_vehicle(),
        rdv_vehicle(),
        **contact_args(),
        model="torque-free",
    )
    assert "torque-free" in str(err)


def test_relative_angular_velocity_required_for_prescribed():
    args = contact_args()
    del args["relative_angular_velocity"]
    raises("relative_angular_velocity", contact, main_vehicle(), rdv_vehicle(), **args)
    raises(
        "relative_angular_velocity",
        contact,
        main_vehicle(),
        rdv_vehicle(),
        **args,
        relative_angular_velocity=None,
        model="prescribed",
    )


def test_unknown_model():
    raises("model", contact, main_vehicle(), rdv_vehicle(), **contact_args(), model="elastic")


def test_vehicles_must_be_vehicles():
    raises("main", contact, {"mass": 1.0}, rdv_vehicle(), **contact_args())
    raises("rendezvous", contact, main_vehicle(), None, **contact_args())


# --------------------------------------------------------------------------
# inertia_tensor and its sign convention


def point_mass_tensor(masses: np.ndarray, points: np.ndarray) -> np.ndarray:
    """I = sum m (|r|^2 1 - r r^T): the ordinary (positive-definite) tensor."""
    r2 = np.sum(points**2, axis=1)
    return np.einsum(
        "k,kij->ij", masses, r2[:, None, None] * np.eye(3) - points[:, :, None] * points[:, None, :]
    )


def test_inertia_tensor_conventions_against_point_masses():
    rng = np.random.default_rng(11)
    masses = rng.uniform(1, 5, 12)
    points = rng.normal(0, 1, (12, 3))
    points -= masses @ points / masses.sum()  # about the mass centre
    tensor = point_mass_tensor(masses, points)
    moments = np.diag(tensor)
    # Conventional products of inertia: +sum m x1 x2, ...
    products = np.array(
        [masses @ (points[:, j] * points[:, k]) for j, k in ((0, 1), (0, 2), (1, 2))]
    )
    assert np.all(np.abs(products) > 1e-3)  # a real test of the sign
    np.testing.assert_allclose(
        inertia_tensor(moments, products, convention="integral"), tensor, rtol=1e-13, atol=1e-13
    )
    # "tensor": the products are already the tensor's off-diagonal entries (-sum m x y).
    np.testing.assert_allclose(
        inertia_tensor(moments, -products, convention="tensor"), tensor, rtol=1e-13, atol=1e-13
    )
    wrong = inertia_tensor(moments, products, convention="tensor")
    assert not np.allclose(wrong, tensor)


def test_inertia_tensor_batched():
    out = inertia_tensor([[1.0, 2.0, 2.5], [2.0, 2.0, 3.0]], [0.1, 0.0, 0.0], convention="integral")
    assert out.shape == (2, 3, 3)
    assert np.all(out[:, 0, 1] == -0.1)


def test_inertia_tensor_needs_a_convention():
    with pytest.raises(TypeError):
        inertia_tensor([1.0, 1.0, 1.0])  # keyword-only, no default
    raises("convention", inertia_tensor, [1.0, 1.0, 1.0], convention="paper")


def test_inertia_tensor_names_the_argument_at_fault():
    raises("moments", inertia_tensor, [1.0, 1.0, 5.0], convention="tensor")
    raises("moments", inertia_tensor, [1.0, np.nan, 1.0], convention="tensor")
    raises("moments", inertia_tensor, [1.0, 1.0], convention="tensor")
    raises("products", inertia_tensor, [1.0, 1.0, 1.0], [5.0, 0.0, 0.0], convention="tensor")
    raises("products", inertia_tensor, [1.0, 1.0, 1.0], [0.0, np.inf, 0.0], convention="tensor")


def test_fast_inertia_check_decides_like_lapack():
    """The batched validation decides positive-definiteness and the triangle
    inequality without an eigen-decomposition (Sylvester's criterion on
    shifted tensors).  Its decisions equal those from ``np.linalg.eigvalsh``
    on tensors placed on both sides of, and very close to, each boundary,
    except inside the documented tolerance bands (smallest/largest moment in
    [PD_TOL, 3 PD_TOL]; (I1 + I2 - I3)/I3 in [-2e-9, -1e-9])."""
    from docking.model.validate import PD_TOL, InputError, inertia

    rng = np.random.default_rng(12)
    n = 4000
    x, y = rng.uniform(0.1, 1.0, (2, n))
    offset = rng.choice([-1.0, 1.0], n) * 10 ** rng.uniform(-14, -2, n)
    z = np.where(rng.random(n) < 0.5, x + y + offset * (x + y), rng.uniform(0.1, 1.0, n))
    x = np.where(rng.random(n) < 0.2, offset * z, x)  # near-zero moments too
    moments = np.stack([x, y, z], axis=1) * 10 ** rng.uniform(-3, 6, n)[:, None]
    q, _ = np.linalg.qr(rng.standard_normal((n, 3, 3)))
    tensors = np.einsum("nij,nj,nkj->nik", q, moments, q)
    tensors = (tensors + np.swapaxes(tensors, 1, 2)) / 2

    lam = np.linalg.eigvalsh(tensors)
    pd_margin = lam[:, 0] / lam[:, 2]
    tri_margin = (lam[:, 0] + lam[:, 1] - lam[:, 2]) / lam[:, 2]
    slow_pd = pd_margin > PD_TOL
    slow_ok = slow_pd & (tri_margin >= -1e-9)
    clear = ~((pd_margin > 0.5 * PD_TOL) & (pd_margin < 4 * PD_TOL))
    clear &= ~((tri_margin > -3e-9) & (tri_margin < -0.5e-9)) | ~slow_pd

    def accepted(t):
        try:
            inertia(t, "I")
        except InputError:
            return False
        return True

    fast_ok = np.array([accepted(t) for t in tensors])
    np.testing.assert_array_equal(fast_ok[clear], slow_ok[clear])
    assert accepted(tensors[slow_ok]) and not accepted(tensors)  # the batch as a whole
    assert clear.sum() > 0.95 * n
    assert slow_pd.sum() > n // 4 and (~slow_pd).sum() > n // 20  # both sides are tested
    assert slow_ok.sum() > n // 4 and (~slow_ok & slow_pd).sum() > n // 20


@needs_cc
def test_compiled_validation_kernel_decides_like_the_numpy_formulas():
    """Long batches are checked by a compiled kernel of the same formulas: on
    tensors and matrices near every threshold its per-case decisions equal the
    numpy ones, and a batch with one bad case still raises, naming the field."""
    from docking.model import validate as v

    rng = np.random.default_rng(5)
    n = 2 * v.KERNEL_BATCH + 3  # a padded last block
    x, y = rng.uniform(0.1, 1.0, (2, n))
    offset = rng.choice([-1.0, 1.0], n) * 10 ** rng.uniform(-14, -6, n)
    z = np.where(rng.random(n) < 0.5, x + y + offset * (x + y), rng.uniform(0.1, 1.0, n))
    x = np.where(rng.random(n) < 0.3, np.abs(offset) * z * 1e2, x)
    moments = np.stack([x, y, z], axis=1) * 10 ** rng.uniform(-3, 6, n)[:, None]
    q, _ = np.linalg.qr(rng.standard_normal((n, 3, 3)))
    tensors = np.einsum("nij,nj,nkj->nik", q, moments, q)
    tensors = (tensors + np.swapaxes(tensors, 1, 2)) / 2
    rots = q * np.sign(np.linalg.det(q))[:, None, None]
    rots = rots + rng.choice([0.0, 1.0], (n, 1, 1)) * 10 ** rng.uniform(-11, -8, (n, 3, 3))
    rots[::7] *= -1.0  # reflections
    for kind, batch, numpy_ok in (
        ("inertia", tensors, lambda f: f[0] & f[1] & f[2]),
        ("rotation", rots, lambda f: (f[0] <= v.ROTATION_TOL) & (f[1] >= 0)),
    ):
        fn = v._kernel(f"check_{kind}_lanes")
        assert fn is not None  # a compiler is there in the test environment
        got = np.empty((n, 1))
        first = fn(n, [np.ascontiguousarray(batch.reshape(n, 9))], [got])
        got = np.isfinite(got.ravel())  # 0 when the case passes, NaN when it fails
        flags = (v._inertia_flags if kind == "inertia" else v._rotation_flags)(v._components(batch))
        want = numpy_ok(flags)
        np.testing.assert_array_equal(got, want)
        assert first == np.flatnonzero(~want)[0]
        assert 0.1 * n < want.sum() < 0.9 * n  # both sides
        good = batch[want]
        good = np.concatenate([good] * (1 + v.KERNEL_BATCH // len(good)))[: v.KERNEL_BATCH + 10]
        (v.inertia if kind == "inertia" else v.rotation)(good, "x")  # accepted
        bad = good.copy()
        bad[-3] = batch[~want][0]
        with pytest.raises(v.InputError, match="^x: "):
            (v.inertia if kind == "inertia" else v.rotation)(bad, "x")


@pytest.mark.parametrize(
    "arg", ["main_point", "rendezvous_point", "relative_velocity", "relative_angular_velocity"]
)
@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_long_batch_non_finite_vector_names_the_case(arg, bad):
    """A long batch runs the compiled kernel before the contact vectors are
    scanned for NaN/inf: a bad case still raises, naming the argument and case."""
    from docking.engine import api as engine

    n = engine.CLOSED_FORM_BLOCK + 5
    kw = {k: np.tile(np.asarray(x, dtype=float), (n, 1)) for k, x in contact_args().items()}
    kw[arg][n - 2, 1] = bad
    main = Vehicle(np.full(n, 1000.0), np.tile(I_GOOD, (n, 1, 1)), name="main")
    rdv = Vehicle(
        np.full(n, 200.0), np.tile(I_GOOD / 5, (n, 1, 1)), attitude=rot_z(0.3), name="rendezvous"
    )
    err = raises(arg, contact, main, rdv, **kw)
    assert f"batch sample {n - 2}" in str(err) and "NaN or inf" in str(err)


@needs_cc
def test_compiled_inertia_check_is_never_looser_on_asymmetry():
    """The compiled check bounds the asymmetry by the trace: every tensor it
    passes is symmetric for the numpy check, and clear asymmetry fails both."""
    from docking.model import validate as v

    rng = np.random.default_rng(11)
    n = v.KERNEL_BATCH + 7
    t = np.tile(I_GOOD, (n, 1, 1)) * 10 ** rng.uniform(-6, 6, n)[:, None, None]
    eps = 10 ** rng.uniform(-13, -6, n) * np.abs(t[:, 0, 1])
    t[:, 0, 1] += eps  # asymmetric, around the tolerance
    fn = v._kernel("check_inertia_lanes")
    got = np.empty((n, 1))
    fn(n, [np.ascontiguousarray(t.reshape(n, 9))], [got])
    kernel_ok = np.isfinite(got.ravel())
    numpy_sym = v._inertia_flags(v._components(t))[0]
    assert not np.any(kernel_ok & ~numpy_sym)
    assert kernel_ok.sum() > n // 10 and (~numpy_sym).sum() > n // 10


@pytest.mark.parametrize(
    ("field", "index", "bad"),
    [
        ("mass", (), -1.0),
        ("mass", (), np.nan),
        ("inertia", (0, 0), -3.0),  # not positive-definite
        ("inertia", (2, 2), 50.0),  # triangle inequality
        ("inertia", (0, 1), 1.0),  # not symmetric
        ("velocity", (1,), np.inf),
        ("angular_velocity", (2,), np.nan),
        ("attitude", (0, 0), 0.5),
    ],
)
def test_long_batch_vehicle_names_the_field_and_case(field, index, bad):
    """A long batch is checked in one compiled pass over every field; one bad
    case still raises, naming the field and the case."""
    from docking.model import validate as v

    n = v.KERNEL_BATCH + 9
    fields = {
        "mass": np.full(n, 200.0),
        "inertia": np.tile(I_GOOD, (n, 1, 1)),
        "velocity": np.zeros((n, 3)),
        "angular_velocity": np.full((n, 3), 0.01),
        "attitude": np.tile(rot_z(0.3), (n, 1, 1)),
    }
    # the compiled pass decides a good batch; without a compiler, the field checks
    assert v.vehicle_accepts(*fields.values()) == HAVE_CC
    Vehicle(**fields, name="rendezvous")  # accepted
    fields[field][(n - 4, *index)] = bad
    assert not v.vehicle_accepts(*fields.values())
    err = raises(f"rendezvous.{field}", Vehicle, **fields, name="rendezvous")
    assert f"batch sample {n - 4}" in str(err)
