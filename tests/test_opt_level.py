"""``$DOCKING_OPT_LEVEL``: the optimisation level of the compiled libraries.

The suite compiles at -O1 (tests/conftest.py: gcc built the libraries
measured 1.4 to 3.6 times faster than at the shipped -O3).  That tests the shipped
libraries only if the level cannot change a number: here the docking engine
and an impact lane kernel are built at the shipped flags (the variable unset,
into a cache of their own) and at -O1 (the run's cache), and evaluated on the
same inputs; every output must be the same bits.  (IEEE arithmetic with no
fast-math and no FMA contraction leaves gcc nothing to change but the speed.)
"""

from __future__ import annotations

import numpy as np
import pytest

from docking.engine import compiled as cc
from tests.conftest import needs_cc


def test_the_level_replaces_every_o_flag_and_keeps_the_rest(monkeypatch):
    monkeypatch.delenv(cc.OPT_LEVEL_ENV, raising=False)
    assert cc.effective_flags(cc.ENGINE_FLAGS) == cc.ENGINE_FLAGS
    monkeypatch.setenv(cc.OPT_LEVEL_ENV, "1")
    assert cc.effective_flags(cc.ENGINE_FLAGS) == (
        "-O1",
        "-fno-semantic-interposition",
        "-ffp-contract=off",
    )
    assert cc.effective_flags(("-ffp-contract=off",)) == ("-O1", "-ffp-contract=off")
    monkeypatch.setenv(cc.OPT_LEVEL_ENV, " 2 ")
    assert cc.effective_flags(("-O3", "-Os")) == ("-O2",)


@pytest.mark.parametrize("value", ["0", "4", "fast", "-O3", "1.5"])
def test_a_bad_level_is_ignored_with_a_notice_naming_the_variable(monkeypatch, capsys, value):
    """It cannot change a number, only a compile's time: like a compiler that
    does not work, it is reported once and the libraries keep their flags."""
    monkeypatch.setenv(cc.OPT_LEVEL_ENV, value)
    monkeypatch.setattr(cc, "_NOTIFIED", set())
    assert cc.effective_flags(cc.ENGINE_FLAGS) == cc.ENGINE_FLAGS
    assert cc.effective_flags(cc.DEFAULT_FLAGS) == cc.DEFAULT_FLAGS
    lines = capsys.readouterr().err.splitlines()
    assert len(lines) == 1 and "DOCKING_OPT_LEVEL" in lines[0] and repr(value) in lines[0]


#: Engine outputs of every phase, the maneuver's integration among them (the
#: engine of every output, the same code with more outputs, takes about 11 s
#: to compile at -O3 here).
OUTPUTS = ("contact_V0", "contact_impulse", "maneuver_Omega_T", "latch_impulse", "latch_HcT")


def _at_level(monkeypatch, tmp_path, compiled_cache, level: str | None, build):
    """``build()`` with ``$DOCKING_OPT_LEVEL`` = level: None, unset (the
    shipped flags), compiled into a cache of its own; "1", the suite's own
    level in the run's cache (the libraries other tests build: a load)."""
    if level is None:
        monkeypatch.setenv("DOCKING_CACHE_DIR", str(tmp_path / "shipped"))
        monkeypatch.delenv(cc.OPT_LEVEL_ENV, raising=False)
    else:
        monkeypatch.setenv("DOCKING_CACHE_DIR", str(compiled_cache))
        monkeypatch.setenv(cc.OPT_LEVEL_ENV, level)
    return build()


@needs_cc
def test_the_engine_gives_the_same_bits_at_the_shipped_level_and_at_o1(
    monkeypatch, tmp_path, compiled_cache
):
    from docking.engine import api as engine
    from docking.io.scenario import builtin

    sc = builtin("paper-example-1")
    st = engine.structure(sc)
    p = np.asarray(engine.pack(sc, st), dtype=float)

    def run():
        assert engine.is_compiled(st, True, outputs=OUTPUTS), "the engine did not compile"
        fn = engine.function(st, compiled=True, outputs=OUTPUTS)
        return [np.asarray(v) for v in fn.call([p])]

    shipped = _at_level(monkeypatch, tmp_path, compiled_cache, None, run)
    fast = _at_level(monkeypatch, tmp_path, compiled_cache, "1", run)
    assert len(shipped) == len(fast) > 0
    for k, (a, b) in enumerate(zip(shipped, fast, strict=True)):
        assert a.tobytes() == b.tobytes(), f"engine output {k} differs between -O3 and -O1"
    assert list((tmp_path / "shipped").glob("docking_engine-*.so")), "no shipped build"


@needs_cc
def test_a_lane_kernel_gives_the_same_bits_at_the_shipped_level_and_at_o1(
    monkeypatch, tmp_path, compiled_cache
):
    """The frictionless impact's kernel (square roots, divisions, the
    finiteness sums) on 203 random cases: 50 blocks of 4 and a padded tail."""
    from docking.engine import api as engine
    from docking.engine import loader
    from docking.phases import impact
    from independent import impact as ind

    name = impact.CLOSED_FORMS["frictionless"]
    gen = loader.load(name)
    d = ind.random_impacts(np.random.default_rng(24), 203)
    d["friction"] = np.zeros(203)
    ins = [np.ascontiguousarray(d[p], dtype=float) for p, _, _ in gen.inputs]
    n = ins[0].shape[0]

    def run():
        kernel = cc.lane_kernel(f"{name}_lanes", flags=engine.FLAGS)
        assert kernel is not None
        outs = [np.empty((n, size)) for size in kernel.sizes_out]
        assert kernel(n, ins, outs) == -1
        return outs

    shipped = _at_level(monkeypatch, tmp_path, compiled_cache, None, run)
    fast = _at_level(monkeypatch, tmp_path, compiled_cache, "1", run)
    for k, (a, b) in enumerate(zip(shipped, fast, strict=True)):
        assert a.tobytes() == b.tobytes(), f"{name} output {k} differs between -O3 and -O1"
