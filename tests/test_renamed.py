"""One word per concept: the old spellings still work for one release and say so.

Each old spelling must give the same parsed value (or run) as the new one, and warn with
a :class:`~taskspace.TaskspaceDeprecationWarning` (a ``taskspace: warning: ...`` line on
the command line) that names the new spelling.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import taskspace as ts
from taskspace.cli import build_parser, main
from taskspace.studies.sweep_run import RunSpec


def _parse(*argv: str):
    with warnings.catch_warnings(record=True) as record:
        warnings.simplefilter("always")
        args = build_parser().parse_args([*argv, "--out", "o"])
    return args, [str(w.message) for w in record if w.category is ts.TaskspaceDeprecationWarning]


@pytest.mark.parametrize(
    ("old", "new", "dest", "value", "says"),
    [
        (
            ["simulate", "--two-link", "--link-errors", "0.01"],
            ["simulate", "--two-link", "--placement-std", "0.01"],
            "placement_std",
            0.01,
            "use --placement-std",
        ),
        (
            ["compare", "--link-errors", "0.002"],
            ["compare", "--placement-std", "0.002"],
            "placement_std",
            0.002,
            "use --placement-std",
        ),
        (
            ["compare", "--mappings", "dls", "pinv"],
            ["compare", "--mapping", "dls", "pinv"],
            "mapping",
            ["dls", "pinv"],
            "use --mapping",
        ),
        (
            ["sweep", "--link-error", "0", "0.05"],
            ["sweep", "--length-error", "0", "0.05"],
            "length_error",
            [0.0, 0.05],
            "use --length-error",
        ),
        (
            ["sweep", "--trajectory", "hold"],
            ["sweep", "--trajectory", "fixed"],
            "trajectory",
            "fixed",
            "use --trajectory fixed",
        ),
        (
            ["sweep", "--arm", "ur5"],
            ["sweep", "--example", "ur5"],
            None,
            "ur5",
            "use --two-link, --example NAME or --urdf PATH",
        ),
    ],
)
def test_old_cli_spellings_parse_to_the_same_and_warn(old, new, dest, value, says) -> None:
    args_old, said = _parse(*old)
    args_new, quiet = _parse(*new)
    assert quiet == []
    assert len(said) == 1 and "deprecated" in said[0] and says in said[0], said
    if dest is None:  # --arm: the same RunSpec arm as --example
        from taskspace.cli.sweep import _arm

        assert _arm(args_old) == _arm(args_new) == value
    else:
        assert getattr(args_old, dest) == getattr(args_new, dest) == value


def test_motors_is_one_option_with_values_everywhere() -> None:
    """``--motors`` alone still means on; ``--motors on|off`` works in every command."""
    for command in (["simulate", "--two-link"], ["compare"]):
        assert _parse(*command)[0].motors == "off"
        assert _parse(*command, "--motors")[0].motors == "on"
        assert _parse(*command, "--motors", "off")[0].motors == "off"
    assert _parse("sweep")[0].motors == "auto"
    assert _parse("sweep", "--motors")[0].motors == "on"


def test_the_command_line_prints_a_deprecated_spelling_as_one_warning_line(tmp_path, capsys):
    argv = ["compare", "--two-link", "--mappings", "transpose", "--duration", "0.1", "--quiet"]
    assert main([*argv, "--out", str(tmp_path)]) == 0
    err = capsys.readouterr().err
    assert "taskspace: warning: --mappings is deprecated" in err and "use --mapping" in err
    assert (tmp_path / "compare.csv").is_file()


def test_runspec_hold_is_the_old_word_for_fixed() -> None:
    with pytest.warns(ts.TaskspaceDeprecationWarning, match="trajectory='fixed'"):
        old = RunSpec(trajectory="hold", duration=0.1)
    assert old == RunSpec(trajectory="fixed", duration=0.1)


# -- the drive type: ``output`` ("torque" | "voltage") on controllers and plants ----------


@pytest.mark.parametrize("motors", [False, True])
def test_plant_voltage_driven_and_input_name_are_old_words_for_output(motors) -> None:
    arm = ts.Arm.two_link()
    plant = ts.Plant(arm, [ts.DCMotor.paper_default()] * arm.nv if motors else None)
    assert plant.output == ("voltage" if motors else "torque")
    with pytest.warns(ts.TaskspaceDeprecationWarning, match=r"Plant\.output == 'voltage'"):
        assert plant.voltage_driven is motors
    with pytest.warns(ts.TaskspaceDeprecationWarning, match=r"use Plant\.output"):
        assert plant.input_name == plant.output


class _OldStylePlant:
    """A plant of the previous release: ``input_name`` or ``voltage_driven``, no ``output``."""

    def __init__(self, plant: ts.Plant, spelling: str) -> None:
        self._plant = plant
        self.arm, self.nq, self.nv = plant.arm, plant.nq, plant.nv
        self.motors, self.motor_arrays = plant.motors, plant.motor_arrays
        setattr(self, spelling, "torque" if spelling == "input_name" else False)
        self.state0, self.stepper = plant.state0, plant.stepper


def _run(plant) -> ts.Result:
    arm = plant.arm
    ctrl = ts.TaskSpaceController(arm, ts.PID(kp=400.0, ki=0.0, kd=40.0), mapping="transpose")
    q0 = np.array([0.3, 0.8])
    # the Python loop on both sides: an old-style plant is not a ts.Plant, so "auto" would
    # give the real one the compiled loop (equal to 1e-12, not bit for bit)
    target = arm.task_position(q0) + 0.01
    return ts.simulate(plant, ctrl, target, duration=0.05, q0=q0, loop="python")


@pytest.mark.parametrize("spelling", ["input_name", "voltage_driven"])
def test_a_plant_with_the_old_word_runs_the_same_and_warns(spelling) -> None:
    plant = ts.Plant(ts.Arm.two_link())
    with warnings.catch_warnings():
        warnings.simplefilter("error", ts.TaskspaceDeprecationWarning)  # nothing old inside
        new = _run(plant)
    assert new.meta["output"] == "torque"
    with pytest.warns(
        ts.TaskspaceDeprecationWarning, match=rf"{spelling} .*use _OldStylePlant\.output"
    ):
        old = _run(_OldStylePlant(plant, spelling))
    np.testing.assert_array_equal(old.q, new.q)
    np.testing.assert_array_equal(old.torque, new.torque)


def test_a_plant_without_any_drive_word_is_refused_by_name() -> None:
    plant = _OldStylePlant(ts.Plant(ts.Arm.two_link()), "input_name")
    del plant.input_name
    with pytest.raises(ts.ParameterError, match="lacks output"):
        _run(plant)
