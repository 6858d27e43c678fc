"""The exception hierarchy: one base, bad values are ValueErrors, wrong types TypeErrors."""
from __future__ import annotations

import inspect

import pytest

from cobot7_env import errors


@pytest.mark.parametrize("name", [n for n, c in vars(errors).items()
                                  if inspect.isclass(c) and issubclass(c, Exception)])
def test_every_error_is_a_cobot7_error(name):
    assert issubclass(getattr(errors, name), errors.Cobot7Error)


def test_value_and_type_errors_keep_their_builtin_meaning():
    for cls in (errors.ModelError, errors.IKError, errors.TrajectoryError, errors.SingularOrientationError):
        assert issubclass(cls, errors.Cobot7ValueError) and issubclass(cls, ValueError)
    assert issubclass(errors.Cobot7TypeError, TypeError)


def test_the_layers_raise_the_hierarchy(model):
    from cobot7_env.model import dynamics as dyn
    from cobot7_env.motion.cases import paper_case

    with pytest.raises(errors.Cobot7ValueError, match=r"q: expected shape \(7,\), got \(3,\)"):
        dyn.mass_matrix(model, [0.0, 0.0, 0.0])
    with pytest.raises(errors.Cobot7ValueError, match="case must be one of"):
        paper_case("square")


@pytest.mark.parametrize("kwargs, message", [
    ({}, "mode: expected one of ('a', 'b'), got 'c'"),
    ({"joined": True}, "mode: expected one of a, b, got 'c'"),
    ({"wording": " must be"}, "mode must be one of ('a', 'b'), got 'c'"),
    ({"wording": ": must be", "error": errors.ModelError}, "mode: must be one of ('a', 'b'), got 'c'"),
])
def test_require_one_of_names_the_argument_the_value_and_the_choices(kwargs, message):
    error = kwargs.get("error", errors.Cobot7ValueError)
    assert errors.require_one_of("mode", "b", ("a", "b"), **kwargs) == "b"
    with pytest.raises(error) as info:
        errors.require_one_of("mode", "c", ("a", "b"), **kwargs)
    assert str(info.value) == message and type(info.value) is error


def test_require_one_of_is_the_check_of_the_callers(model):
    """Callers keep their messages word for word through the helper (one message per wording)."""
    from cobot7_env.export.mujoco import check_integrator
    from cobot7_env.tasks.track import TrackTask

    with pytest.raises(errors.Cobot7ValueError) as info:
        check_integrator("Euler")
    assert str(info.value) == "integrator: expected one of ('implicitfast', 'RK4'), got 'Euler'"
    with pytest.raises(errors.Cobot7ValueError) as info:
        TrackTask(model, path="square")
    assert str(info.value) == "path must be one of ('circle', 'line', 'random'), got 'square'"
    with pytest.raises(errors.ModelError) as info:
        errors.require_one_of("variant", "papr", ("default", "paper"), wording=": must be", error=errors.ModelError)
    assert "variant: must be one of ('default', 'paper'), got 'papr'" == str(info.value)


def test_the_runtime_errors_of_plants_and_tasks_are_cobot7_errors_and_runtime_errors():
    for cls in (errors.PlantClosedError, errors.PlantNotResetError, errors.EngineConnectionError,
                errors.SamplingError):
        assert issubclass(cls, errors.Cobot7Error) and issubclass(cls, RuntimeError)
    for cls in (errors.PlantClosedError, errors.PlantNotResetError, errors.EngineConnectionError):
        assert issubclass(cls, errors.PlantError)


def test_a_closed_plant_raises_plant_closed_error(model):
    pytest.importorskip("mujoco")
    from cobot7_env.plants.mujoco import MujocoPlant

    plant = MujocoPlant(model)
    plant.close()
    with pytest.raises(errors.PlantClosedError, match="MujocoPlant: closed"):
        plant.state()


def test_a_task_that_finds_no_sample_raises_sampling_error(monkeypatch):
    import numpy as np

    from cobot7_env.tasks import track

    monkeypatch.setattr(track, "_inside", lambda points: False)  # no path is ever inside the region
    with pytest.raises(errors.SamplingError, match=f"after {track.MAX_ATTEMPTS} draws"):
        track.random_trajectory(np.random.default_rng(0))


@pytest.mark.parametrize("n, text", [(1e9, "10^9"), (3e8, "~3x10^8"), (420, "420"), (2.5e14, "~2.5x10^14"),
                                     (float("inf"), "inf")])
def test_order_of_says_a_cost_as_a_power_of_ten(n, text):
    assert errors.order_of(n) == text
