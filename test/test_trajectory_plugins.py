"""A trajectory of one's own is one class (doc/laws.md): found by module:Class or entry point,
validated, run headless on the reference path (said once), refused with a reason when malformed."""

import math
from dataclasses import dataclass

import pytest

from quad_rbf_ipid.laws.controller import Controller, ControllerParams
from quad_rbf_ipid.profile import CONTROLLER_SCHEMA, ProfileError, check_value
from quad_rbf_ipid.trajectory import TRAJECTORIES, TRAJECTORY_TYPES, TrajectoryError, make_reference
from quad_rbf_ipid.trajectory_template import Circle

CIRCLE = "quad_rbf_ipid.trajectory_template:Circle"


@dataclass(frozen=True)
class HasOwnField:
    name = "bad"
    wobble: float = 1.0

    def __call__(self, t):
        return (0.0,) * 12


def test_the_built_in_trajectories_are_registered_first():
    assert TRAJECTORIES.names()[:4] == TRAJECTORY_TYPES


def test_a_module_class_trajectory_takes_the_shared_parameters_by_name():
    ref = make_reference(CIRCLE, radius=2.0, omega=0.5, psi=0.3, center=(1.0, 0.0, 1.5), decay=9.0)
    assert ref == Circle(radius=2.0, omega=0.5, psi=0.3, center=(1.0, 0.0, 1.5))
    x = ref(math.pi)                                   # w t = pi/2: at (cx + R, cy, cz)
    assert x[:3] == pytest.approx((3.0, 0.0, 1.5)) and x[9] == 0.3
    h = 1e-6                                           # the derivatives are the derivatives
    for i in range(3):
        assert (ref(1.0 + h)[i] - ref(1.0 - h)[i]) / (2 * h) == pytest.approx(ref(1.0)[3 + i], abs=1e-6)


def test_the_controller_follows_it_and_the_validator_accepts_it():
    assert check_value(CONTROLLER_SCHEMA["trajectory.type"], CIRCLE) == CIRCLE
    c = Controller(ControllerParams(trajectory_type=CIRCLE, trajectory_radius=2.0))
    c.step(0.0, (0.0,) * 12)
    assert c.ref[:3] == pytest.approx((0.0, 2.0, 0.0))


@pytest.mark.parametrize("name, why", [
    ("no_such_trajectory", "unknown"),
    ("quad_rbf_ipid.trajectory_template:Nope", "has no attribute"),
    ("no_such_module_x:Circle", "cannot import module"),
    (f"{__name__}:HasOwnField", "wobble"),
])
def test_a_bad_trajectory_is_refused_with_the_reason(name, why):
    with pytest.raises(ProfileError, match=why):
        check_value(CONTROLLER_SCHEMA["trajectory.type"], name)
    with pytest.raises((TrajectoryError, ValueError), match=why):
        make_reference(name)


def test_headless_runs_take_the_reference_path_and_say_it_once(capsys, monkeypatch):
    from sim_node.experiments import kernel
    from sim_node.experiments.kernel import compiled_terms, engine_for

    monkeypatch.setattr(kernel, "_TOLD", set())

    cp = ControllerParams(trajectory_type=CIRCLE)
    assert compiled_terms(cp) is None and compiled_terms(ControllerParams()) is not None
    if kernel.engine() != "kernel":
        pytest.skip("no compiled kernel here: every run takes the reference path")
    assert engine_for(cp) == "python" and engine_for(cp) == "python" and engine_for(ControllerParams()) == "kernel"
    err = capsys.readouterr().err
    assert err.count(f"trajectory {CIRCLE!r} has no compiled step") == 1, err
