"""The physical first contact (``model="impact"``): Stronge's energetic
restitution with Coulomb friction, for arbitrary 3-D bodies.

The pieces, each derived or integrated once:

- ``impact_collision`` (generated, derive/impact.py): the collision matrix K
  and the approach velocity u^- of the contact points, from the bodies;
- :func:`docking.phases.impact_integration.impulse_function`: the impulse Pi
  on m by integration in normal-impulse space (slip, stick, renewed slip);
- ``impact_response`` (generated): both vehicles' states, the loads on M and
  the energy after an impulse Pi;
- the closed forms ``contact_impact_frictionless`` (mu = 0) and
  ``contact_impact_sticking`` (mu = inf, or a contact that sticks from the
  start), generated.

:func:`contact_function` composes the first three into one CasADi function,
``contact_impact``, with the ports of the other contact models' closed forms
plus ``normal``, ``restitution`` and ``friction``; the engine calls it in its
graph, so the impact is differentiable and batched like the other models.
"""

from __future__ import annotations

import functools
import hashlib
from pathlib import Path

import casadi as ca
import numpy as np

from docking.engine import compiled as _compiled
from docking.engine import loader as _loader
from docking.phases import impact_integration as ii

#: The inputs the impact shares with the generated impact functions, in order.
COMMON = (
    "M",
    "I",
    "U0",
    "Lambda0",
    "m",
    "i",
    "C",
    "u0",
    "lambda0",
    "main_point",
    "rendezvous_point",
)
#: The outputs of every impact path, in order (``contact_impact`` adds ``mode_codes``).
OUTPUTS = (
    "V0",
    "v0",
    "Omega0",
    "omega0",
    "impulse",
    "torque",
    "energy_loss",
    "H0c",
    "normal_impulse",
    "friction_impulse",
    "separation_velocity",
    "relative_velocity",
    "relative_angular_velocity",
    "energy_loss_friction",
)
CLOSED_FORMS = {
    "frictionless": "contact_impact_frictionless",
    "sticking": "contact_impact_sticking",
}
#: Outputs the lane kernels of the closed forms add to the forms' own
#: (derive/emit/lanes.py emits :func:`lane_function`): ``separation_rate``
#: u+.n with n the normal as given, so that a long batch's ``separating``
#: comes out of the kernel's one pass over memory instead of a second pass
#: over u+ and n.
LANE_EXTRAS: dict[str, tuple[str, ...]] = {
    name: ("separation_rate",) for name in CLOSED_FORMS.values()
}


def lane_function(fn: ca.Function) -> ca.Function:
    """The closed form ``fn`` (an SX function) with the outputs of
    :data:`LANE_EXTRAS` appended: ``separation_rate`` = u+.n, the raw normal's
    components times ``separation_velocity``'s summed in order,
    ((u0 n0 + u1 n1) + u2 n2): the operations, and so the bits, of
    the separation rate :func:`docking.phases.contact.contact` computes
    for a short batch.  The form's own outputs
    are the same expressions, so the kernel's numbers for them do not change."""
    ins = fn.sx_in()
    outs = fn.call(ins)
    u = outs[fn.index_out("separation_velocity")]
    n = ins[fn.index_in("normal")]
    rate = u[0] * n[0] + u[1] * n[1]
    rate = rate + u[2] * n[2]
    return ca.Function(
        fn.name(),
        ins,
        [*outs, rate],
        fn.name_in(),
        [*fn.name_out(), *LANE_EXTRAS[fn.name()]],
    )


def mode_names(codes) -> tuple[str, ...]:
    """The mode sequence of one case from its ``mode_codes`` (zeros dropped)."""
    return tuple(
        ii.MODE_NAMES[int(c)] for c in np.asarray(codes).ravel() if int(c) in ii.MODE_NAMES
    )


@functools.cache
def contact_function() -> ca.Function:
    """``contact_impact``: the common inputs, ``normal`` (3, normalised here),
    ``restitution`` e and ``friction`` mu (finite, >= 0) -> :data:`OUTPUTS`
    and ``mode_codes`` (3; 1 slip, 2 stick, 3 slip in a new direction, 0 none;
    not differentiable).  Matrices are row-major 9-vectors, as in the
    generated functions."""
    collision = _loader.load("impact_collision").function
    response = _loader.load("impact_response").function
    args = {
        name: ca.MX.sym(name, collision.sparsity_in(k))
        for k, name in enumerate(collision.name_in())
    }
    normal = ca.MX.sym("normal", 3)
    e = ca.MX.sym("restitution")
    mu = ca.MX.sym("friction")
    col = collision.call(args)
    n = normal / ca.norm_2(normal)
    K = _loader_matrix(col["K"])
    imp = ii.impulse_function().call({"K": K, "u_minus": col["u_minus"], "n": n, "e": e, "mu": mu})
    Pi = imp["Pi"]
    res = response.call({**args, "Pi": Pi})
    Pn = ca.dot(Pi, n)
    outs = {name: res[name] for name in OUTPUTS if name in res}
    # an impact that does not end (a jam) has no impulse: NaN, refused by the callers
    outs["normal_impulse"] = ca.if_else(imp["stuck"] > 0, float("nan"), Pn)
    outs["friction_impulse"] = -(Pi - Pn * n)
    # The loss less the normal impulse's share (1 - e^2)|W_c|: the two parts then
    # add up to the loss exactly (the integrated friction work, imp["Ef"], agrees
    # to the integration's tolerance).
    outs["energy_loss_friction"] = res["energy_loss"] + (1 - e * e) * imp["Wc"]
    outs["mode_codes"] = imp["modes"]
    names = [*OUTPUTS, "mode_codes"]
    inputs = [*args.values(), normal, e, mu]
    return ca.Function(
        "contact_impact",
        inputs,
        [outs[k] for k in names],
        [*args, "normal", "restitution", "friction"],
        names,
    )


def _loader_matrix(flat: ca.MX) -> ca.MX:
    """A generated 3x3 output (a row-major 9-vector, or already 3x3) as 3x3."""
    if flat.shape == (3, 3):
        return flat
    return ca.reshape(flat, 3, 3).T


@functools.cache
def _key() -> str:
    """What the compiled ``contact_impact`` is built from: the generated
    functions and this module and the integration's sources."""
    h = hashlib.sha256(repr(sorted(_loader.manifest()["files"].items())).encode())
    for path in (__file__, ii.__file__):
        h.update(Path(path).read_bytes())
    return h.hexdigest()


def runner(compiled: bool = True) -> ca.Function:
    """``contact_impact`` as it runs: compiled to C once per machine when a
    compiler works (the frictional integration is a few hundred steps per
    case: about 100x faster compiled), else the CasADi virtual machine."""
    if compiled:
        fn, ok = _compiled.compile_keyed(
            "contact_impact",
            [_key()],
            contact_function,
            flags=_compiled.ENGINE_FLAGS,
            announce="compiling the frictional impact to C (once per machine, about 10 s)...",
        )
        if ok:
            return fn
    return contact_function()


@functools.lru_cache(maxsize=32)
def _mapped(fn: ca.Function, n: int) -> ca.Function:
    return fn.map(n, "serial")


@functools.lru_cache(maxsize=8)
def _ports(fn: ca.Function) -> tuple[tuple, tuple]:
    """((name, size) of every input, (name, size, shape) of every output) of ``fn``."""
    ins = tuple((fn.name_in(k), fn.sparsity_in(k).numel()) for k in range(fn.n_in()))
    outs = []
    for k in range(fn.n_out()):
        shape = fn.sparsity_out(k).shape
        outs.append((fn.name_out(k), shape[0] * shape[1], () if shape == (1, 1) else (shape[0],)))
    return ins, tuple(outs)


def general(
    args: dict[str, np.ndarray], batch: int | None, compiled: bool = True
) -> dict[str, np.ndarray]:
    """:func:`contact_function` on validated arrays (``args`` by port name,
    each ``(batch, *shape)`` or one case): the frictional path of
    :func:`docking.phases.contact.contact`.

    The mapped function reads and writes numpy arrays in place through its
    buffer: case k of a port of size s is numbers k s .. (k + 1) s - 1 of a
    C-ordered (n, s) array, which is the column-major (s, n) matrix of the map."""
    fn = runner(compiled)
    n = 1 if batch is None else batch
    ins, outs = _ports(fn)
    buf, trigger = _mapped(fn, n).buffer()
    keep = []
    for k, (name, size) in enumerate(ins):
        a = np.asarray(args[name], dtype=float).reshape(-1, size)
        if a.shape[0] != n:  # one case for all: n copies (the map reads n)
            a = np.broadcast_to(a, (n, size))
        a = np.ascontiguousarray(a)  # no copy when it is already
        keep.append(a)
        buf.set_arg(k, memoryview(a.reshape(-1)))
    out = {}
    for k, (name, size, logical) in enumerate(outs):
        res = np.empty((n, size))
        buf.set_res(k, memoryview(res.reshape(-1)))
        out[name] = res.reshape((n, *logical)) if batch is not None else res.reshape(logical)
    trigger()
    if buf.ret() != 0:
        raise RuntimeError("contact_impact: the evaluation failed")
    return out
