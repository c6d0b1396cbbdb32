"""Compiled C path: agrees with the CasADi VM, is cached, and falls back without a compiler."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

import independent as ind
from derive.emit import lanes
from docking.engine import api as engine
from docking.engine import batch as _batch
from docking.engine import compiled as cc
from docking.engine import loader as _loader
from docking.studies import sweep as sw
from tests.conftest import loaded_idss_text, needs_cc

DISPERSIONS = """
[dispersions]
"rendezvous.velocity" = { distribution = "normal", sigma = [0.01, 0.005, 0.005] }
"rendezvous.attitude" = { distribution = "rotation", max_angle = 0.05 }
"main.inertia" = { distribution = "normal", sigma = [2e4, 2e4, 2e4], max_angle = 0.05 }
"latch.main_point" = { distribution = "normal", sigma = 0.05 }
"""
LOADED = loaded_idss_text()


pytestmark = pytest.mark.usefixtures("compiled_cache")


@needs_cc
@pytest.mark.parametrize("name", ["contact_prescribed", "contact_torque_free"])
def test_compiled_contact_agrees_with_vm_and_with_linear_solve(name):
    gen = _loader.load(name)
    rng = np.random.default_rng(4)
    cc._LOADED.clear()  # load (or build) it from this session's cache directory
    n = engine.CLOSED_FORM_BLOCK + 701  # compiled lane kernel, the last block padded
    args = ind.random_contact_args(n, rng)
    a = engine.closed_form(name, args, n, compiled=True)
    assert list(cc.cache_dir().glob(f"{name}_lanes-*.so"))  # it was compiled
    b = _batch.evaluate(gen, args, n)  # the VM, 16 cases per call
    for key in a:
        scale = np.maximum(1.0, np.abs(b[key]))
        assert np.max(np.abs(a[key] - b[key]) / scale) <= 1e-12, key
    if name == "contact_prescribed":
        for k in (0, 351, n - 1):
            ref = ind.solve_contact(
                *(
                    args[x][k]
                    for x in (
                        "M",
                        "I",
                        "m",
                        "i",
                        "C",
                        "U0",
                        "Lambda0",
                        "u0",
                        "lambda0",
                        "main_point",
                        "rendezvous_point",
                        "qdot_c",
                        "nu0",
                    )
                )
            )
            rel = np.abs(a["impulse"][k] - ref["impulse"]).max() / np.abs(ref["impulse"]).max()
            assert rel < 1e-9


@needs_cc
def test_compiled_and_vm_sweeps_agree(tmp_path):
    p = tmp_path / "s.toml"
    p.write_text(LOADED + DISPERSIONS)
    a = sw.sweep(p, 300, seed=9, compiled=True)
    b = sw.sweep(p, 300, seed=9, compiled=False)
    assert a.compiled and not b.compiled
    assert np.max(np.abs(a.columns["latch_impulse"])) > 1.0
    for k, col in b.columns.items():
        scale = max(1.0, float(np.max(np.abs(col))))
        assert np.max(np.abs(a.columns[k] - col)) <= 1e-12 * scale, k


@needs_cc
def test_cache_key_and_reuse(tmp_path, monkeypatch):
    monkeypatch.setenv("DOCKING_CACHE_DIR", str(tmp_path))
    fn = _loader.load("latch").function.map(3, "serial")
    f1, ok1 = cc.compile_function(fn)
    libs = sorted(tmp_path.glob("*.so"))
    assert ok1 and len(libs) == 1
    mtime = libs[0].stat().st_mtime_ns
    cc._LOADED.clear()
    f2, ok2 = cc.compile_function(fn)  # found on disk, not rebuilt
    assert ok2 and libs[0].stat().st_mtime_ns == mtime
    assert f2.name_in() == fn.name_in() and f2.name_out() == fn.name_out()
    # other flags -> another library (not only another -O level: the suite
    # may set one for every library, $DOCKING_OPT_LEVEL)
    cc.compile_function(fn, flags=("-O2", "-fno-semantic-interposition"))
    assert len(list(tmp_path.glob("*.so"))) == 2


def _fallback_sweep(tmp_path, monkeypatch, capfd):
    """A sweep with a compiler that does not exist: one notice, then the VM."""
    monkeypatch.setenv("DOCKING_CACHE_DIR", str(tmp_path))  # empty: nothing cached
    monkeypatch.setenv("DOCKING_CC", str(tmp_path / "no-such-cc"))
    cc._NOTIFIED.clear()
    cc._LOADED.clear()
    sw._engine_cached.cache_clear()
    fn = _loader.load("contact_prescribed").function.map(4, "serial")
    f, ok = cc.compile_function(fn)
    assert not ok and f is fn
    err = capfd.readouterr().err
    assert err.count("\n") == 1 and "not found" in err and "virtual machine" in err
    p = tmp_path / "s.toml"
    p.write_text(LOADED + DISPERSIONS)
    res = sw.sweep(p, 40, seed=1)
    assert not res.compiled
    assert "virtual machine" not in capfd.readouterr().err  # notice once per compiler
    # the compiler parameter overrides the environment as well
    f, ok = cc.compile_function(_loader.load("latch").function, compiler=str(tmp_path / "nope"))
    assert not ok
    return p, res


def test_missing_compiler_falls_back_to_the_vm(tmp_path, monkeypatch, capfd):
    _fallback_sweep(tmp_path, monkeypatch, capfd)


@needs_cc
def test_the_fallback_gives_the_compiled_numbers(tmp_path, monkeypatch, capfd):
    p, res = _fallback_sweep(tmp_path, monkeypatch, capfd)
    monkeypatch.delenv("DOCKING_CC")
    sw._engine_cached.cache_clear()
    ref = sw.sweep(p, 40, seed=1)
    assert ref.compiled
    for k, col in ref.columns.items():
        assert np.max(np.abs(res.columns[k] - col)) <= 1e-12 * max(1.0, np.max(np.abs(col))), k


@needs_cc
@pytest.mark.parametrize("vector", [True, False])
def test_lane_kernel_is_the_vm_bit_for_bit(vector):
    """The lane kernel's C (vector form, or per-lane loops) gives the VM's
    numbers exactly, on every operation the translator knows, NaN and signed
    zeros included, with a broadcast input, a padded last block and the index
    of the first non-finite case."""
    x = ca.SX.sym("x", 3)
    y = ca.SX.sym("y")
    a, b, c = x[0], x[1], x[2]
    outs = [
        a / b - c * y,
        ca.fmax(ca.fabs(a), b) + ca.fmin(c, y),
        ca.if_else(a < b, c, y),
        ca.logic_and(a <= c, b != y) + ca.logic_or(a == b, ca.logic_not(c < 0)),
        -(a * a) + 1e-300 * b,
        ca.if_else(y > 0, a, np.nan),
        2.0 * a - c,  # casadi's "(2.*a)": a literal inside the expression
    ]
    fn = ca.Function("lane_probe", [x, y], [ca.vertcat(*outs[:3]), ca.vertcat(*outs[3:])])
    source = lanes.lane_source(fn, f"probe_{vector}", vector=vector)
    assert ("for (l = 0; l < W; l++) a" in source) != vector  # no per-lane fallback
    kernel = cc.compile_lanes(f"probe_{vector}", source)
    assert kernel is not None  # the compiler the marker found
    rng = np.random.default_rng(2)
    n = 4 * 50 + 3
    xs = rng.choice([-2.0, -1.0, -0.0, 0.0, 0.5, 1.0, np.nan, np.inf], (n, 3))
    ys = rng.choice([-1.0, 0.75, -0.0, np.nan], n)
    # y broadcast (strides read at run time), or one per case (every port packed:
    # the kernel's loop with compile-time strides)
    for y0 in (np.array([0.75]), np.array([-1.0]), ys):
        o1, o2 = np.empty((n, 3)), np.empty((n, 4))
        first = kernel(n, [xs, y0], [o1, o2])
        want = [np.asarray(m) for m in fn.map(n)(xs.T, y0 if y0.size == n else y0[0])]
        np.testing.assert_array_equal(o1, want[0].T)
        np.testing.assert_array_equal(o2, want[1].T)
        assert np.array_equal(np.signbit(o1), np.signbit(want[0].T))
        bad = ~np.isfinite(np.hstack([want[0].T, want[1].T])).all(axis=1)
        assert first == (np.flatnonzero(bad)[0] if bad.any() else -1)


def test_closed_form_never_overwrites_a_result_that_is_alive():
    """Output blocks are recycled only when no array of an earlier result is
    alive: a kept result (or one view of it) keeps its numbers."""
    rng = np.random.default_rng(8)
    n = engine.CLOSED_FORM_BLOCK + 5
    first, second = ind.random_contact_args(n, rng), ind.random_contact_args(n, rng)
    kept = engine.closed_form("contact_prescribed", first, n)
    want = {k: a.copy() for k, a in kept.items()}
    view = kept["H0c"][:, 1]
    other = engine.closed_form("contact_prescribed", second, n)
    assert not any(np.shares_memory(kept[k], other[k]) for k in kept)
    del kept
    again = engine.closed_form("contact_prescribed", second, n)  # only `view` is alive
    np.testing.assert_array_equal(view, want["H0c"][:, 1])
    assert not np.shares_memory(view, again["H0c"])
    for key, a in again.items():
        np.testing.assert_array_equal(a, other[key])


def test_the_runtime_compiles_the_committed_c_and_parses_none():
    """The lane kernels are C committed in generated/c/ (hashed by the
    manifest); the runtime reads them as they are: no regex module, no
    translation of CasADi's C text."""
    import ast
    import hashlib

    from tests.conftest import ROOT

    files = _loader.manifest()["files"]
    kernels = sorted(p for p in files if p.startswith("c/"))
    assert {"c/contact_prescribed_lanes.c", "c/latch_lanes.c", "c/check_rotation_lanes.c"} <= set(
        kernels
    )
    for rel in kernels:
        text = (ROOT / "generated" / rel).read_text()
        assert hashlib.sha256(text.encode()).hexdigest() == files[rel], rel
        assert cc.lane_source(rel[2:-2]) == text
    assert cc.lane_source("no_such_kernel") is None
    tree = ast.parse((ROOT / "docking" / "engine" / "compiled.py").read_text())
    imported = {a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names}
    imported |= {n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)}
    assert "re" not in imported and "string" not in imported


@needs_cc
@pytest.mark.parametrize("name", ["contact_prescribed", "contact_torque_free", "latch"])
def test_emitted_lane_kernel_is_the_vm_bit_for_bit(name):
    """The committed kernel of a closed form (generated/c/<name>_lanes.c)
    gives the virtual machine's numbers exactly, case by case, on a batch
    with a padded last block and one input broadcast over it."""
    gen = _loader.load(name)
    rng = np.random.default_rng(12)
    n = 4 * 60 + 3
    args = ind.random_contact_args(n, rng)
    if name == "latch":
        args.update(
            C_T=args["C"],
            q_T=rng.uniform(-5, 5, (n, 3)),
            qdot_rel_T=rng.uniform(-0.1, 0.1, (n, 3)),
            nu_T=rng.uniform(-0.02, 0.02, (n, 3)),
            Omega_T=args["Lambda0"],
            VC_T=args["U0"],
            latch_point=args["main_point"],
        )
    args["M"] = np.array(args["M"][0])  # one case for all: read with stride 0
    kernel = cc.lane_kernel(f"{name}_lanes", flags=engine.FLAGS)
    assert kernel is not None
    ins = [np.ascontiguousarray(args[p], dtype=float) for p, _, _ in gen.inputs]
    outs = [np.empty((n, s[0] * s[1])) for _, s, _ in gen.outputs]
    assert kernel(n, ins, outs) == -1  # every case finite
    sizes = [s[0] * s[1] for _, s, _ in gen.inputs]
    cols = [
        a.reshape(n, k).T if a.size == n * k else a.reshape(k, 1)
        for a, k in zip(ins, sizes, strict=True)
    ]
    vm = gen.function.map(n)(*cols)  # the VM: a broadcast column serves every case
    for (pname, _, _), got, want in zip(gen.outputs, outs, vm, strict=True):
        np.testing.assert_array_equal(got, np.asarray(want).T, err_msg=pname)
