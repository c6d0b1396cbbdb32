"""``docking.simulate_many`` (issue 24, item 2): many scenarios through the
batched engine give what ``simulate`` gives for each, in the order given, with
errors naming the scenario; the N-th VM run of one structure says how to get
the compiled engine, once."""

from __future__ import annotations

import numpy as np
import pytest

import docking
from docking.engine import evaluate
from docking.io.cli import main
from docking.io.scenario import builtin_dict


def _variant(name: str, k: int) -> docking.Scenario:
    d = builtin_dict(name)
    rng = np.random.default_rng(k)
    d["rendezvous"]["mass"] = float(d["rendezvous"]["mass"]) * (1 + 0.05 * rng.standard_normal())
    v = np.asarray(d["rendezvous"]["velocity"], float) + 0.003 * rng.standard_normal(3)
    d["rendezvous"]["velocity"] = v.tolist()
    return docking.Scenario.from_dict(d, name=f"{name}-{k}")


def _same(a, b) -> None:
    for part in ("contact", "maneuver", "latch"):
        x, y = getattr(a, part), getattr(b, part)
        assert (x is None) == (y is None), part
        if x is None:
            continue
        dx, dy = x.to_dict(), y.to_dict()
        assert dx.keys() == dy.keys(), part
        for key in dx:
            u, w = np.asarray(dx[key]), np.asarray(dy[key])
            if u.dtype.kind in "fc":
                scale = max(float(np.max(np.abs(w), initial=0.0)), 1e-300)
                assert np.max(np.abs(u - w), initial=0.0) <= 1e-12 * scale, (part, key)
            else:
                assert np.array_equal(u, w), (part, key)


def test_mixed_structures_come_back_in_order_as_simulate_gives_them():
    scenarios = [
        _variant("idss-3d", 0),
        "paper-example-1",
        _variant("idss-3d", 1),
        "impact-bounce",  # an impact without a maneuver
        _variant("torque-free-capture", 2),
        _variant("idss-3d", 3),
    ]
    many = docking.simulate_many(scenarios, compiled=False)
    assert len(many) == len(scenarios)
    for got, sc in zip(many, scenarios, strict=True):
        want = docking.simulate(sc)
        assert got.scenario.name == want.scenario.name
        _same(got, want)


def test_errors_name_the_scenario(tmp_path):
    import tomli_w

    d = builtin_dict("paper-example-1")
    d["main"]["mass"] = -1.0
    bad = tmp_path / "bad.toml"
    bad.write_bytes(tomli_w.dumps(d).encode())
    with pytest.raises(docking.InputError) as err:
        docking.simulate_many(["paper-example-1", "paper-example-2", bad], compiled=False)
    assert err.value.field.startswith("scenarios[2]") and "main.mass" in str(err.value)
    with pytest.raises(docking.InputError) as err:
        docking.simulate_many(["paper-example-1", 3.0], compiled=False)
    assert err.value.field == "scenarios[1]"
    with pytest.raises(docking.InputError) as err:
        docking.simulate_many(["no-such-file.toml"], compiled=False)
    assert err.value.field.startswith("scenarios[0]")
    with pytest.raises(docking.InputError) as err:
        docking.simulate_many("paper-example-1")
    assert err.value.field == "scenarios"
    with pytest.raises(docking.InputError) as err:
        docking.simulate_many(["paper-example-1"], compiled="yes")
    assert err.value.field == "compiled"
    assert docking.simulate_many([]) == []


def test_the_vm_hint_is_said_once_after_repeated_vm_runs(capsys):
    sc = docking.Scenario.from_dict(builtin_dict("paper-example-2"), name="hint")
    for _ in range(evaluate.VM_HINT_AFTER + 5):
        evaluate.run(sc, compiled=False)
    err = capsys.readouterr().err
    assert err.count("simulate_many") == 1 and "docking compile" in err


def test_compile_refuses_a_bad_scenario_naming_the_key(tmp_path, capsys):
    import tomli_w

    d = builtin_dict("paper-example-1")
    d["main"]["mass"] = "heavy"

    path = tmp_path / "bad.toml"
    path.write_bytes(tomli_w.dumps(d).encode())
    assert main(["compile", str(path)]) == 2
    assert "main.mass" in capsys.readouterr().err
