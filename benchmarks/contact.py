"""Batched contact throughput: the casadi VM against a numpy 12x12 solve.

For each contact model, on the same seeded random 3-D cases (non-principal
inertias, random attitudes, mass ratios 1e-3..1e3):

``numpy``
    Eqs. (1)-(4) (or the appendix) assembled as an (N, 12, 12) system and
    solved with one batched ``np.linalg.solve`` (LAPACK per case); timed with
    and without the assembly.  It yields V0, v0, Omega0, omega0 only.
``VM raw, one case per call``
    The generated function mapped over N cases (``Function.map(N, "serial")``)
    with zero-copy buffers; only the evaluation is timed.
``VM raw, 16 cases per call``
    The same function unrolled 16 times (still an SX function run by the VM)
    and mapped over N/16 calls: what the public API evaluates.
``docking.engine.batch.evaluate``
    The public evaluation path (slicing into pieces, buffers), no validation.
``docking.phases.contact``
    The public API with vehicles built beforehand (it validates the contact
    geometry), and including building the two vehicles (validation of masses,
    inertia tensors and attitudes).

The VM paths compute all 22 outputs (V0, v0, Omega0, omega0, impulse, torque,
energy loss, H0c).  Every path runs ``repeat`` times, the paths interleaved
round by round (:func:`benchmarks.interleaved`), on one core; rates are at the
median time, with the range of the ns/case beside them.
"""

from __future__ import annotations

import platform
from dataclasses import dataclass

import casadi as ca
import numpy as np

from benchmarks import Side, sides
from docking import Vehicle, contact
from docking.engine.batch import CHUNK, evaluate, unrolled
from docking.engine.loader import load

NAME = "contact"
MODELS = {"prescribed": "contact_prescribed", "torque-free": "contact_torque_free"}
TARGET = 1e6  # cases/s through the VM, one core


# --------------------------------------------------------------------------
# Cases


def _rotations(rng: np.random.Generator, n: int) -> np.ndarray:
    q, r = np.linalg.qr(rng.standard_normal((n, 3, 3)))
    q = q * np.sign(np.diagonal(r, axis1=1, axis2=2))[:, None, :]
    q[np.linalg.det(q) < 0, :, 0] *= -1
    return q


def _inertias(rng: np.random.Generator, n: int, scale: np.ndarray) -> np.ndarray:
    x, y = rng.uniform(0.5, 2.0, (2, n))
    z = rng.uniform(np.abs(x - y), x + y)  # triangle inequality
    d = np.stack([x, y, z], axis=1) * scale[:, None]
    r = _rotations(rng, n)
    return np.einsum("nij,nj,nkj->nik", r, d, r)


def random_cases(n: int, seed: int = 0) -> dict[str, np.ndarray]:
    """``n`` random physical cases, keyed by the generated functions' input names."""
    rng = np.random.default_rng(seed)
    M = 10 ** rng.uniform(2, 4, n)
    m = M * 10 ** rng.uniform(-3, 3, n)
    return {
        "M": M,
        "I": _inertias(rng, n, M),
        "U0": rng.standard_normal((n, 3)),
        "Lambda0": 0.1 * rng.standard_normal((n, 3)),
        "m": m,
        "i": _inertias(rng, n, m),
        "C": _rotations(rng, n),
        "u0": rng.standard_normal((n, 3)),
        "lambda0": 0.1 * rng.standard_normal((n, 3)),
        "main_point": rng.standard_normal((n, 3)),
        "rendezvous_point": rng.standard_normal((n, 3)),
        "qdot_c": 0.1 * rng.standard_normal((n, 3)),
        "nu0": 0.05 * rng.standard_normal((n, 3)),
    }


# --------------------------------------------------------------------------
# numpy baseline: Eqs. (1)-(4) as 12x12 systems


def _skew(v: np.ndarray) -> np.ndarray:
    s = np.zeros(v.shape[:-1] + (3, 3))
    s[..., 0, 1], s[..., 0, 2], s[..., 1, 2] = -v[..., 2], v[..., 1], -v[..., 0]
    s[..., 1, 0], s[..., 2, 0], s[..., 2, 1] = v[..., 2], -v[..., 1], v[..., 0]
    return s


def assemble(d: dict[str, np.ndarray], model: str) -> tuple[np.ndarray, np.ndarray]:
    """(A, b) of shapes (N, 12, 12), (N, 12); unknowns [V0, v0, Omega0, omega0]."""
    n = d["M"].shape[0]
    M, m = d["M"][:, None, None], d["m"][:, None, None]
    C = d["C"]
    iM = C @ d["i"] @ np.swapaxes(C, 1, 2)
    P = -d["main_point"]
    p = -np.einsum("nij,nj->ni", C, d["rendezvous_point"])
    eye = np.broadcast_to(np.eye(3), (n, 3, 3))
    SP, Sp = _skew(P), _skew(p)
    A = np.zeros((n, 12, 12))
    b = np.zeros((n, 12))
    A[:, 0:3, 0:3], A[:, 0:3, 3:6] = M * eye, m * eye
    b[:, 0:3] = d["M"][:, None] * d["U0"] + d["m"][:, None] * d["u0"]
    A[:, 6:9, 0:3], A[:, 6:9, 3:6], A[:, 6:9, 6:9], A[:, 6:9, 9:12] = -eye, eye, -SP, Sp
    b[:, 6:9] = d["qdot_c"]
    sig_M = np.einsum("nij,nj->ni", d["I"], d["Lambda0"]) + d["M"][:, None] * np.cross(P, d["U0"])
    sig_m = np.einsum("nij,nj->ni", iM, d["lambda0"]) + d["m"][:, None] * np.cross(p, d["u0"])
    if model == "prescribed":
        A[:, 3:6, 0:3], A[:, 3:6, 3:6] = M * SP, m * Sp
        A[:, 3:6, 6:9], A[:, 3:6, 9:12] = d["I"], iM
        b[:, 3:6] = sig_M + sig_m
        A[:, 9:12, 6:9], A[:, 9:12, 9:12] = -eye, eye
        b[:, 9:12] = d["nu0"]
    else:
        A[:, 3:6, 0:3], A[:, 3:6, 6:9] = M * SP, d["I"]
        b[:, 3:6] = sig_M
        A[:, 9:12, 3:6], A[:, 9:12, 9:12] = m * Sp, iM
        b[:, 9:12] = sig_m
    return A, b


def vehicles(d: dict) -> tuple[Vehicle, Vehicle]:
    """Both Vehicles of the cases ``d`` (:func:`random_cases`), validated as a user's are."""
    main = Vehicle(d["M"], d["I"], d["U0"], d["Lambda0"], name="main")
    rdv = Vehicle(d["m"], d["i"], d["u0"], d["lambda0"], d["C"], name="rendezvous")
    return main, rdv


def public_contact(d: dict, model: str, main=None, rdv=None):
    """``docking.phases.contact`` of the cases ``d`` through the public API (the
    Vehicles built, and so validated, here unless given)."""
    if main is None:
        main, rdv = vehicles(d)
    extra = {"relative_angular_velocity": d["nu0"]} if model == "prescribed" else {}
    return contact(
        main,
        rdv,
        main_point=d["main_point"],
        rendezvous_point=d["rendezvous_point"],
        relative_velocity=d["qdot_c"],
        model=model,
        **extra,
    )


def numpy_solve(A: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.linalg.solve(A, b[..., None])[..., 0]


# --------------------------------------------------------------------------
# Timing


@dataclass(frozen=True)
class Row:
    side: Side
    cases: int

    @property
    def label(self) -> str:
        return self.side.label

    @property
    def rate(self) -> float:
        """Cases per second at the median time."""
        return self.cases / self.side.median


def buffered(fn: ca.Function, inputs: list[np.ndarray], outputs: list[np.ndarray]):
    buf, trigger = fn.buffer()
    for k, a in enumerate(inputs):
        buf.set_arg(k, memoryview(a))
    for k, a in enumerate(outputs):
        buf.set_res(k, memoryview(a))
    return buf, trigger


def run_model(model: str, d: dict[str, np.ndarray], repeat: int) -> dict:
    n = d["M"].shape[0]
    gen = load(MODELS[model])
    names = [name for name, _, _ in gen.inputs]
    inputs = [np.ascontiguousarray(d[name].reshape(n, -1)) for name in names]
    outputs = [np.empty((n, s[0] * s[1])) for _, s, _ in gen.outputs]

    A, b = assemble(d, model)
    plain = gen.function.map(n, "serial")
    keep1 = buffered(plain, inputs, outputs)
    keep1[1]()
    reference = [o.copy() for o in outputs]

    whole = n - n % CHUNK
    chunked = unrolled(gen.function).map(whole // CHUNK, "serial")
    keep2 = buffered(chunked, [a[:whole] for a in inputs], [o[:whole] for o in outputs])
    keep2[1]()
    same = all(
        np.array_equal(o[:whole], r[:whole]) for o, r in zip(outputs, reference, strict=True)
    )

    args = {name: d[name] for name in names}
    main, rdv = vehicles(d)
    paths = [
        ("numpy: assemble + batched np.linalg.solve", lambda: numpy_solve(*assemble(d, model)), n),
        ("numpy: batched np.linalg.solve only", lambda: numpy_solve(A, b), n),
        ("VM raw, 1 case per call (map N, buffers)", keep1[1], n),
        (f"VM raw, {CHUNK} cases per call (unrolled)", keep2[1], whole),
        ("docking.engine.batch.evaluate (no validation)", lambda: evaluate(gen, args, n), n),
        (
            "docking.phases.contact (vehicles prebuilt)",
            lambda: public_contact(d, model, main, rdv),
            n,
        ),
        (
            "docking.phases.contact incl. building both Vehicles",
            lambda: public_contact(d, model),
            n,
        ),
        ("  of which: building both Vehicles (validation)", lambda: vehicles(d), n),
    ]
    timed = sides([(label, fn) for label, fn, _ in paths], repeat)
    rows = [Row(side, cases) for side, (_, _, cases) in zip(timed, paths, strict=True)]

    x = numpy_solve(A, b)
    vm = np.concatenate([reference[k] for k in range(4)], axis=1)  # V0, v0, Omega0, omega0
    agree = float(np.max(np.abs(vm - x) / np.max(np.abs(x), axis=1, keepdims=True)))
    return {
        "model": model,
        "instructions": gen.function.n_instructions(),
        "rows": rows,
        "agree": agree,
        "chunked_identical": same,
    }


def report(results: list[dict], n: int) -> str:
    lines = [
        f"contact throughput, {n} cases, one core, median of interleaved runs "
        f"({platform.processor() or platform.machine()}; casadi {ca.__version__}, "
        f"numpy {np.__version__})",
    ]
    for r in results:
        rows = r["rows"]
        base = rows[0].rate
        lines.append(
            f"\nmodel {r['model']}: {r['instructions']} VM instructions per case; VM and numpy "
            f"agree to {r['agree']:.1e} (relative); unrolled == per-case: "
            f"{r['chunked_identical']}"
        )
        lines.append(
            f"  {'path':52s} {'cases/s':>12s} {'ns/case':>9s} {'min-max':>15s} {'x numpy':>8s}"
        )
        for row in rows:
            lo, hi = (1e9 * t / row.cases for t in (min(row.side.times), max(row.side.times)))
            lines.append(
                f"  {row.label:52s} {row.rate:12.4g} {1e9 / row.rate:9.1f} "
                f"{f'{lo:.1f}-{hi:.1f}':>15s} {row.rate / base:8.2f}"
            )
        vm = max(row.rate for row in rows if row.label.startswith("VM raw"))
        verdict = "meets" if vm >= TARGET else "misses"
        lines.append(
            f"  faster VM path {vm / 1e6:.2f} M cases/s (median): {verdict} the 1 M cases/s target"
        )
    return "\n".join(lines)


def main(cases: int = 100_000, repeat: int = 7) -> None:
    d = random_cases(cases)
    results = [run_model(model, d, repeat) for model in MODELS]
    print(report(results, cases))


if __name__ == "__main__":
    main()
