"""Fuzzing the entry points (issue 25, acceptance): hypothesis over API calls
(``docking.contact``, ``docking.latch``, ``docking.simulate`` on mutated
built-in scenario dicts) and over mutated scenario TOML through the command
line.  The only outcomes accepted:

- from Python, a result whose every number is finite, or an ``InputError``
  (``ScenarioError`` included) naming a field;
- from the command line, exit 0 (or 3, a load limit of the file's own
  ``[limits]``), or a clean exit 2: one line on stderr naming a key, and no
  traceback.

The values drawn include the types that used to leak through the coercion
rule: buffers (``bytearray``, ``memoryview``), ``np.timedelta64``, bools nested
in arrays, numpy arrays where a name is expected, ``Decimal``, ``complex``,
dates.  Seeded and bounded in ``make test`` (about 30 s in all);
``DOCKING_SLOW_TESTS=1`` draws ten times as many examples.
"""

from __future__ import annotations

import contextlib
import copy
import datetime
import io
import math
import os
import re
from decimal import Decimal
from fractions import Fraction

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import docking
from docking import InputError, Vehicle
from docking.io.cli import main
from docking.io.scenario import Scenario, builtin_dict, builtin_names
from docking.io.toml_writer import dumps_toml

SLOW = os.environ.get("DOCKING_SLOW_TESTS") == "1"


def bounded(n: int) -> settings:
    """Seeded (the same examples every run) and bounded."""
    return settings(
        max_examples=n * (10 if SLOW else 1),
        deadline=None,
        derandomize=True,
        database=None,
        suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
    )


@pytest.fixture
def small_budget(monkeypatch):
    """A step budget of 50,000 (the built-in scenarios need far fewer), so that
    a drawn case at the step limit fails in a moment rather than seconds;
    every cached integrator is rebuilt with it."""
    import docking.phases.maneuver as mv
    from docking.engine import build as eng

    def clear():
        eng.graph.cache_clear()
        eng.split.cache_clear()

    monkeypatch.setattr(mv, "_MAX_STEPS", 50_000)
    monkeypatch.setattr(mv, "_CACHE", {})
    monkeypatch.setattr(eng, "_LOADED", {})
    clear()
    yield
    clear()


# ------------------------------------------------------------------ values

#: The types the coercion rule must refuse (issue 25, item 12, and issue 12's).
LEAKY = [
    bytearray(b"abc"),
    memoryview(b"abc"),
    memoryview(np.array([1.0, 2.0, 3.0])),
    np.timedelta64(5, "s"),
    np.array(np.timedelta64(5, "s")),
    [1.0, np.array(True), 0.0],
    [1.0, np.bool_(False), 0.0],
    [[1.0, 0.0, 0.0], [0.0, True, 0.0], [0.0, 0.0, 1.0]],
    np.array([1.0, 0.0, 0.0], dtype=object),
    np.array(["prescribed"]),
    np.array("prescribed"),
    np.str_("prescribed"),
    Decimal("1.5"),
    [Decimal("1.5"), 0.0, 0.0],
    Fraction(3, 2),
    1 + 2j,
    [1 + 2j, 0.0, 0.0],
    datetime.date(2020, 1, 1),
    datetime.datetime(2020, 1, 1, 12, 0),
    datetime.time(7, 32),
    [datetime.date(2020, 1, 1), 0.0, 0.0],
    np.datetime64("2020-01-01"),
    True,
    np.bool_(True),
    None,
    "1.5",
    b"1",
    {"a": 1.0},
    [],
    [[]],
    object(),
    10**400,
    float("nan"),
    float("inf"),
    -float("inf"),
    [float("nan"), 0.0, 0.0],
    [1e300, 1e300, 1e300],
    -1.0,
    0.0,
    -0.0,
    1e-300,
    1e300,
    np.float32(1.5),
    np.int64(3),
    np.array([1.0, 2.0]),
    np.zeros((3, 3)),
    np.eye(3) * 1e300,
]

#: Of those, the ones that are neither a real number, numpy numeric data nor
#: a name anywhere a scenario or the API takes a value: where one of them is
#: passed, the outcome must be an InputError (a result means it leaked
#: through, as bytearray(b"abc") used to pass for [97, 98, 99]).
MUST_REFUSE = [
    v
    for v in LEAKY
    if isinstance(
        v,
        (bytearray, memoryview, np.timedelta64, Decimal, Fraction, complex, datetime.date),
    )
    or isinstance(v, (datetime.time, np.datetime64, bool, np.bool_, bytes))
    or v is None
    or (isinstance(v, np.ndarray) and v.dtype.kind in "mU")
    or (isinstance(v, int) and not isinstance(v, bool) and abs(v) > 10**300)
    or (
        isinstance(v, list)
        and any(isinstance(x, (np.ndarray, np.bool_, Decimal, complex, datetime.date)) for x in v)
    )
    or (
        isinstance(v, list)
        and any(isinstance(x, list) and True in x and any(y is True for y in x) for x in v)
    )
    or type(v) is object
]


def _poisoned(x) -> bool:
    """Whether ``x`` holds (by identity) one of :data:`MUST_REFUSE`."""
    if any(x is v for v in MUST_REFUSE):
        return True
    if isinstance(x, dict):
        return any(_poisoned(v) for v in x.values())
    if isinstance(x, list):
        return any(_poisoned(v) for v in x)
    return False


numbers = st.one_of(
    st.floats(-1e6, 1e6, allow_nan=False, allow_infinity=False),
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(-(10**6), 10**6),
)
#: Half of the draws are the leaky types (the ones a fuzzer rarely makes).
values = st.one_of(
    st.sampled_from(LEAKY),
    st.sampled_from(MUST_REFUSE),
    st.sampled_from(MUST_REFUSE),
    numbers,
    st.lists(numbers, min_size=0, max_size=4),
    st.text(max_size=8),
)


def _finite(x, where: str = "result") -> None:
    """Every number reachable from ``x`` (dataclasses, dicts, lists, arrays) is finite."""
    if isinstance(x, (bool, np.bool_, str, bytes, type(None))):
        return
    if isinstance(x, (int, float, np.number)):
        assert math.isfinite(float(x)), where
    elif isinstance(x, np.ndarray):
        if x.dtype.kind in "fc":
            assert np.all(np.isfinite(x)), where
        elif x.dtype == object:
            for k, v in enumerate(x.ravel()):
                _finite(v, f"{where}[{k}]")
    elif isinstance(x, dict):
        for k, v in x.items():
            _finite(v, f"{where}.{k}")
    elif isinstance(x, (list, tuple)):
        for k, v in enumerate(x):
            _finite(v, f"{where}[{k}]")
    elif hasattr(x, "__dataclass_fields__"):
        for k in x.__dataclass_fields__:
            _finite(getattr(x, k), f"{where}.{k}")


def _named(err: InputError) -> None:
    """An InputError names a field, in one short line."""
    field = getattr(err, "field", None)
    assert field and isinstance(field, str), repr(err)
    assert "\n" not in str(err).strip() or isinstance(err, docking.ScenarioError), str(err)


# ------------------------------------------------------------------ scenario dicts


def _leaves(d, prefix=()):
    """Paths to every value of a scenario dict (into lists of tables too)."""
    if isinstance(d, dict):
        for k, v in d.items():
            yield (*prefix, k)
            yield from _leaves(v, (*prefix, k))
    elif isinstance(d, list) and d and all(isinstance(x, dict) for x in d):
        for k, v in enumerate(d):
            yield from _leaves(v, (*prefix, k))


#: Keys whose huge values would only make a long (valid) run: scaled, not replaced.
TIMED = {"duration", "samples", "rtol"}


@st.composite
def mutated_scenarios(draw):
    """A built-in scenario dict with one to three values replaced (by a value of
    ``values``, a scaled copy, another key's value, or nothing)."""
    d = builtin_dict(draw(st.sampled_from(builtin_names())))
    for _ in range(draw(st.sampled_from([1, 1, 1, 2, 3]))):
        paths = list(_leaves(d))
        path = draw(st.sampled_from(paths))
        parent = d
        for k in path[:-1]:
            parent = parent[k]
        key = path[-1]
        how = draw(st.sampled_from(["replace", "replace", "replace", "scale", "delete", "swap"]))
        if key in TIMED and how == "replace":
            how = "scale"
        if how == "delete":
            del parent[key]
        elif how == "scale":
            factor = draw(st.sampled_from([-1.0, 0.0, 1e-3, 0.5, 2.0, 10.0]))
            old = parent[key]
            try:
                new = (np.asarray(old, dtype=float) * factor).tolist()
            except (TypeError, ValueError):
                new = old
            if key == "samples":
                new = int(min(max(abs(float(np.asarray(new))), 0), 400))
            parent[key] = new
        elif how == "swap":
            other = draw(st.sampled_from(paths))
            src = d
            try:
                for k in other:
                    src = src[k]
            except (KeyError, IndexError, TypeError):
                continue
            try:
                parent[key] = copy.deepcopy(src)
            except TypeError:  # it holds a memoryview: only a leaf may be shared
                if not isinstance(src, (dict, list)):
                    parent[key] = src
        else:
            parent[key] = draw(values)
    return d


def _simulate(d: dict):
    refuse = _poisoned(d)
    try:
        sc = Scenario.from_dict(d)
    except InputError as err:
        _named(err)
        return None
    try:
        r = docking.simulate(sc)
    except InputError as err:
        _named(err)
        return None
    assert not refuse, f"a value that is not a number was accepted: {d}"
    _finite(r.contact, "contact")
    _finite(r.maneuver, "maneuver")
    _finite(r.latch, "latch")
    _finite(r.to_dict(), "to_dict")
    return r


@bounded(60)
@given(d=mutated_scenarios())
def test_simulate_on_mutated_scenario_dicts(small_budget, d):
    _simulate(d)


# ------------------------------------------------------------------ contact and latch

I3 = np.diag([1000.0, 1200.0, 1500.0])
i3 = np.diag([200.0, 250.0, 300.0])

CONTACT = {
    "main.mass": 5000.0,
    "main.inertia": I3,
    "main.velocity": [0.0, 0.0, 0.0],
    "main.angular_velocity": [0.0, 0.0, 0.01],
    "rendezvous.mass": 800.0,
    "rendezvous.inertia": i3,
    "rendezvous.velocity": [-0.1, 0.02, 0.0],
    "rendezvous.angular_velocity": [0.0, 0.01, 0.0],
    "rendezvous.attitude": np.eye(3),
    "main_point": [1.0, 0.2, 0.0],
    "rendezvous_point": [0.5, 0.0, 0.0],
    "model": "prescribed",
    "normal": [1.0, 0.0, 0.0],
    "restitution": 0.5,
    "friction": 0.3,
    "relative_velocity": [0.01, 0.0, 0.0],
    "relative_angular_velocity": [0.0, 0.0, 0.001],
}

#: The arguments each contact model takes beyond the vehicles and points.
MODEL_ARGS = {
    "prescribed": ("relative_velocity", "relative_angular_velocity"),
    "torque-free": ("relative_velocity", "relative_angular_velocity"),
    "impact": ("normal", "restitution", "friction"),
}


def _vehicles(kw: dict) -> tuple[Vehicle, Vehicle]:
    def one(name):
        args = {k.split(".", 1)[1]: v for k, v in kw.items() if k.startswith(name + ".")}
        return Vehicle(name=name, **args)

    return one("main"), one("rendezvous")


@bounded(60)
@given(
    changes=st.dictionaries(st.sampled_from(sorted(CONTACT)), values, min_size=1, max_size=3),
    model=st.sampled_from(["prescribed", "torque-free", "impact", np.array("impact"), 3]),
)
def test_contact_api(changes, model):
    """A finite contact result, or an InputError; an InputError whenever a
    value that is not a number (or a model that is not a string) is passed.
    Unchanged, every model succeeds (the test is not vacuous)."""
    kw = {**CONTACT, "model": model, **changes}
    name = kw["model"] if isinstance(kw["model"], str) else "prescribed"
    extra = MODEL_ARGS.get(name, ())
    other = {a for args in MODEL_ARGS.values() for a in args} - set(extra)
    used = {k: v for k, v in kw.items() if k not in other}
    refuse = _poisoned(list(used.values())) or not isinstance(kw["model"], str)
    try:
        main_v, rdv = _vehicles(kw)
        r = docking.contact(
            main_v,
            rdv,
            main_point=kw["main_point"],
            rendezvous_point=kw["rendezvous_point"],
            model=kw["model"],
            **{k: kw[k] for k in extra},
        )
    except InputError as err:
        _named(err)
        return
    assert not refuse, f"accepted: {used}"
    _finite(r, "contact")


LATCH = {
    "relative_attitude": np.eye(3),
    "q": [1.0, 0.1, 0.0],
    "qdot_rel": [0.01, 0.0, 0.0],
    "nu": [0.0, 0.0, 0.001],
    "Omega_T": [0.0, 0.001, 0.0],
    "VC_T": [0.0, 0.0, 0.0],
    "latch_point": [0.9, 0.1, 0.0],
}


@bounded(40)
@given(
    changes=st.dictionaries(
        st.sampled_from(sorted({**LATCH, "main.mass": 0, "rendezvous.inertia": 0})),
        values,
        min_size=1,
        max_size=3,
    )
)
def test_latch_api(changes):
    vehicles = {k: changes.pop(k) for k in list(changes) if "." in k}
    kw = {**LATCH, **changes}
    try:
        main_v, rdv = _vehicles({**{k: CONTACT[k] for k in CONTACT if "." in k}, **vehicles})
        r = docking.latch(main_v, rdv, **kw)
    except InputError as err:
        _named(err)
        return
    assert not _poisoned([*changes.values(), *vehicles.values()]), f"accepted: {changes, vehicles}"
    _finite(r, "latch")


# ------------------------------------------------------------------ the command line

#: TOML literals dumps_toml cannot write (dates, non-finite, odd arrays).
RAW = [
    "nan",
    "inf",
    "-inf",
    "1e400",
    "-1e400",
    "1979-05-27",
    "1979-05-27T07:32:00Z",
    "1979-05-27T07:32:00",
    "07:32:00",
    "[1979-05-27, 0.0, 0.0]",
    "[nan, 0.0, 0.0]",
    "[1, true, 3]",
    "[[1.0, 0.0, 0.0], [0.0, true, 0.0], [0.0, 0.0, 1.0]]",
    "[]",
    "[[]]",
    "{ a = 1 }",
    '"abc"',
    '""',
    "true",
    "0x7fffffffffffffff",
    "123456789012345678901234567890",
    "-0.0",
    "1e300",
    "[1e300, 1e300, 1e300]",
    "[[1e300, 0, 0], [0, 1e300, 0], [0, 0, 1e300]]",
]

_MARK = "@@raw@@"

#: Raw literals no key takes (dates and times, bools inside arrays): exit 2.
RAW_REFUSED = {
    r for r in RAW if r[:1].isdigit() and ("-" in r[1:] or ":" in r) or "true" in r[1:]
} | {"[1979-05-27, 0.0, 0.0]"}


@st.composite
def mutated_files(draw):
    """(TOML text, dict it came from): a mutated scenario, one value possibly
    a raw TOML literal."""
    d = draw(mutated_scenarios())
    raw = None
    paths = [p for p in _leaves(d) if not isinstance(_get(d, p), (dict, list))]
    if paths and draw(st.booleans()):
        path = draw(st.sampled_from(paths))
        if path[-1] not in TIMED:
            raw = draw(st.sampled_from(RAW))
            _set(d, path, _MARK)
    try:
        text = dumps_toml(_plain(d))
    except (TypeError, ValueError):  # a value no TOML file can hold
        return dumps_toml(builtin_dict("idss-3d")), False
    if raw is not None:
        text = text.replace(f'"{_MARK}"', raw)
    return text, raw in RAW_REFUSED or _poisoned(d)


def _get(d, path):
    for k in path:
        d = d[k]
    return d


def _set(d, path, value):
    _get(d, path[:-1])[path[-1]] = value


def _plain(x):
    """What a TOML file can hold: numpy values as Python ones; the rest
    as it is (dumps_toml refuses what it cannot write)."""
    if isinstance(x, dict):
        return {k: _plain(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_plain(v) for v in x]
    if isinstance(x, np.ndarray):
        return _plain(x.tolist())
    if isinstance(x, np.generic):
        return x.item()
    return x


@bounded(50)
@given(text=mutated_files(), command=st.sampled_from(["run", "check"]))
def test_cli_on_mutated_scenario_files(small_budget, tmp_path, text, command):
    text, refuse = text
    path = tmp_path / "s.toml"
    path.write_text(text)
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main([command, str(path)])
    stderr = err.getvalue()
    assert "Traceback" not in stderr, stderr
    assert code in (0, 2, 3), (code, stderr)
    assert code == 2 or not refuse, f"accepted:\n{text}"
    if code == 2:
        lines = [ln for ln in stderr.splitlines() if ln.strip()]
        assert lines, "exit 2 without a message"
        assert not lines[0].startswith("error: internal"), stderr
        if command == "check":  # one line per problem, "key: reason", then a count
            assert re.fullmatch(r".*: \d+ problem\(s\)", lines[-1]), stderr
            for ln in lines[:-1]:
                assert re.match(r"[\w.\[\]-]+: \S", ln), stderr
        elif len(lines) > 1:  # a ScenarioError: a header, then one indented line per problem
            assert re.fullmatch(r"(error: )?\S.* \d+ problems.*:", lines[0]), stderr
            for ln in lines[1:]:
                assert re.match(r"\s+[\w.\[\]-]+: \S", ln), stderr
        else:
            assert re.match(r"(error: )?[\w.\[\]/ -]+: \S", lines[0]), stderr
    else:
        assert "nan" not in out.getvalue().lower().split(), out.getvalue()
