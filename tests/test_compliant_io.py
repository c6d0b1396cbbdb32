"""The compliant model's scenario side (issue 22): its keys parsed into the
ContactSpec, every bad value refused naming its key, the round trip through
``to_dict``, and the arguments handed to ``docking.capture``."""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest

from docking import InputError
from docking.io import schema
from docking.io.scenario import (
    CaptureSpec,
    ContactSpec,
    GuideSpec,
    ProbeSpec,
    Scenario,
    builtin,
    builtin_dict,
)


@pytest.fixture
def pd() -> dict:
    return builtin_dict("probe-drogue")


def fields(d: dict) -> list[str]:
    return [e.field for e in Scenario.validate(d)]


def test_probe_drogue_parses_into_the_contact_spec():
    sc = builtin("probe-drogue")
    ct = sc.contact
    assert ct.model == "compliant" and ct.stiffness == 2.0e5 and ct.restitution == 0.5
    assert ct.damping is None and ct.friction == 0.1 and ct.duration > 0
    assert ct.friction_velocity is None  # the default, given where it acts
    (probe,) = ct.probes
    (guide,) = ct.guides
    assert isinstance(probe, ProbeSpec) and probe.radius == 0.05
    assert isinstance(guide, GuideSpec) and guide.shape == "cone"
    assert guide.half_angle_deg == 30.0
    assert isinstance(ct.capture, CaptureSpec)
    # the socket is the capture: the chain after it reads these two
    assert ct.socket_implied
    assert np.array_equal(ct.main_point, ct.capture.point)
    assert np.array_equal(ct.rendezvous_point, probe.center)
    assert np.array_equal(sc.rendezvous_position, [12.7, 0.12, 0.0])


def test_capture_arguments_are_the_contracts_keywords():
    sc = builtin("probe-drogue")
    kw = sc.capture_arguments()
    assert set(kw) == {
        "position",
        "probes",
        "guides",
        "capture",
        "stiffness",
        "damping",
        "restitution",
        "friction",
        "friction_velocity",
        "duration",
    }
    assert kw["friction_velocity"] == schema.FRICTION_VELOCITY == 1e-3
    assert kw["probes"] == [{"center": [2.6, 0.0, 0.0], "radius": 0.05}]
    assert kw["guides"][0] == {
        "shape": "cone",
        "point": [9.3, 0.0, 0.0],
        "axis": [1.0, 0.0, 0.0],
        "half_angle_deg": 30.0,
        "length": 0.6,
    }
    assert kw["damping"] is None and kw["restitution"] == 0.5
    with pytest.raises(InputError, match="compliant"):
        builtin("idss-3d").capture_arguments()
    with pytest.raises(InputError, match="contact.model"):
        sc.solve_contact()


def test_round_trip_through_to_dict(pd):
    sc = Scenario.from_dict(pd)
    d = sc.to_dict()
    assert "main_point" not in d["contact"] and d["rendezvous"]["position"] == [12.7, 0.12, 0.0]
    again = Scenario.from_dict(copy.deepcopy(d))
    assert again.to_dict() == d
    assert again.capture_arguments().keys() == sc.capture_arguments().keys()


def test_a_plane_guide_takes_no_cone_keys(pd):
    pd["contact"]["guide"].append(
        {"shape": "plane", "point": [9.0, 0.0, 0.0], "axis": [1.0, 0.0, 0.0], "length": 1.0}
    )
    assert fields(pd) == ["contact.guide[1].length"]
    pd["contact"]["guide"][1] = {"shape": "cone", "point": [9.0, 0, 0], "axis": [1.0, 0, 0]}
    assert fields(pd) == ["contact.guide[1].half_angle_deg", "contact.guide[1].length"]


def test_the_gap_of_a_cone_and_a_plane_in_closed_form():
    """Written out: a sphere on a cone's axis at axial distance x has gap
    x sin(alpha) - r; at a point of the wall it is -r; past the extent
    L cos(alpha) it has none.  A plane's is the height above it minus r."""
    alpha = 25.0
    cone = GuideSpec("cone", [1.0, 2.0, 3.0], [0.0, 0.0, 2.0], alpha, 0.8)
    a = math.radians(alpha)
    for x in (0.1, 0.4, 0.7):
        assert cone.gap([1.0, 2.0, 3.0 + x], 0.05) == pytest.approx(x * math.sin(a) - 0.05)
    s = 0.5  # slant distance along the wall, in the x-z plane of the guide
    wall = [1.0 + s * math.sin(a), 2.0, 3.0 + s * math.cos(a)]
    assert cone.gap(wall, 0.05) == pytest.approx(-0.05, abs=1e-12)
    assert cone.gap([1.0, 2.0, 3.0 + 0.8 * math.cos(a) + 1e-6], 0.05) is None
    assert cone.gap([1.0, 2.0, 2.99], 0.05) is None
    plane = GuideSpec("plane", [0.0, 0.0, 1.0], [0.0, 3.0, 4.0])
    assert plane.gap([0.0, 3.0, 5.0], 0.5) == pytest.approx(5.0 - 0.5)


def test_a_probe_inside_a_guide_at_the_start_is_refused(pd):
    pd["rendezvous"]["position"] = [12.2, 0.35, 0.0]  # probe 0.3 m in, outside the wall
    errors = Scenario.validate(pd)
    assert [e.field for e in errors] == ["contact.probe[0].center"]
    assert "inside contact.guide[0]" in errors[0].reason
    pd["rendezvous"]["position"] = [12.2, 0.0, 0.0]  # on the axis: clear of the wall
    assert fields(pd) == []


def test_a_probe_that_starts_captured_is_refused(pd):
    pd["rendezvous"]["position"] = [9.43 + 2.6, 0.0, 0.0]
    errors = Scenario.validate(pd)
    assert "contact.probe[0].center" in [e.field for e in errors]
    assert any("starts captured" in e.reason for e in errors)


@pytest.mark.parametrize(
    "key, value, field",
    [
        ("restitution", 0.0, "contact.restitution"),
        ("friction", math.inf, "contact.friction"),
        ("normal", [1.0, 0.0, 0.0], "contact.normal"),
        ("relative_velocity", [0.0, 0.0, 0.0], "contact.relative_velocity"),
    ],
)
def test_keys_the_compliant_model_refuses(pd, key, value, field):
    pd["contact"][key] = value
    assert field in fields(pd)


def test_compliant_keys_belong_to_the_compliant_model(pd):
    d = builtin_dict("impact-bounce")
    d["contact"]["stiffness"] = 1e5
    d["rendezvous"]["position"] = [1.0, 0.0, 0.0]
    d["limits"] = {"contact_force": 1e4}
    got = fields(d)
    assert {"contact.stiffness", "rendezvous.position", "limits.contact_force"} <= set(got)
    del pd["contact"]["probe"], pd["contact"]["capture"]
    assert {"contact.probe", "contact.capture"} <= set(fields(pd))


def test_a_maneuver_after_a_capture_starts_from_it(pd):
    pd["maneuver"]["translation"] = "minimum-jerk"
    assert fields(pd) == ["maneuver.translation"]


def test_the_specs_check_from_python():
    with pytest.raises(InputError) as err:
        ContactSpec(
            model="compliant",
            stiffness=-1.0,
            probes=[{"center": [1.0, 0.0], "radius": 0.1}],
            guides=[{"shape": "cone", "point": [0, 0, 0], "axis": [1, 0, 0], "half_angle_deg": 0}],
            capture={"point": [0, 0, 0], "radius": 0.1, "max_speed": -1},
        )
    got = [e.field for e in getattr(err.value, "errors", [err.value])]
    assert got == [
        "contact.stiffness",
        "contact.probe[0].center",
        "contact.guide[0].half_angle_deg",
        "contact.capture.max_speed",
    ]
    with pytest.raises(InputError, match=r"contact\.main_point: missing"):
        ContactSpec(model="prescribed")
