"""Parameter validation in solvers.make: every parameter's check and its valid range, messages exact."""

from __future__ import annotations

import pytest

import robots
import solvers
from robots.errors import InputError

# (solver, parameter, a bad value, the valid range the message must give)
BAD = [
    ("dls", "damping", 0.0, "> 0"),
    ("dls", "max_step", -1.0, "> 0 (inf to disable)"),
    ("dls", "limits", "clip", "clamp or ignore or wrap"),
    ("pinv", "max_step", float("nan"), "> 0 (inf to disable)"),
    ("jacobian-inverse", "max_cond", 1.0, "> 1"),
    ("jacobian-transpose", "alpha", 0.0, "'auto' or a number > 0"),
    ("jacobian-transpose", "alpha", "fast", "'auto' or a number > 0"),
    ("nullspace", "gains", -0.1, "a number >= 0 or a non-empty list of numbers >= 0 (one per joint)"),
    ("nullspace", "gains", [0.1, -0.5], "a number >= 0 or a non-empty list of numbers >= 0 (one per joint)"),
    ("nullspace", "posture", [0.0, float("inf")], "None (the robot's home) or a list of finite angles (one per joint)"),
    ("alt-jacobian", "limits", None, "clamp or ignore or wrap"),
    ("sdls", "gamma_max", 0, "> 0"),
    ("dls-adaptive", "method", "svd", "singular-value or manipulability"),
    ("dls-adaptive", "lambda_max", -0.05, "> 0"),
    ("dls-adaptive", "epsilon", 0.0, "> 0"),
    ("dls-adaptive", "w0", float("inf"), "> 0"),
    ("lm", "variant", "wampler", "sugihara or chan"),
    ("lm", "bias", 0.0, "> 0"),
    ("lm", "chan_k", -1, "> 0"),
    ("lm", "rot_weight", 0.0, "> 0"),
    ("lm", "safeguard", 1, "True or False"),
    ("lm", "limits", "soft", "clamp or ignore or wrap"),
    ("qp", "dt", 0.0, "> 0 (inf to disable)"),
    ("qp", "bias", -1e-5, "> 0"),
    ("qp", "rot_weight", True, "> 0"),
    ("qp", "avoid_collisions", "yes", "True or False"),
    ("qp", "collision_margin", -0.01, ">= 0 [m]"),
    ("qp", "collision_detect", 0.0, "> 0 [m]"),
    ("qp", "collision_gain", 1.5, "in (0, 1]"),
    ("ccd", "rot_weight", -0.1, ">= 0"),
    ("ccd", "order", "forward", "reverse or importance"),
    ("ccd", "limits", "none", "clamp or ignore or wrap"),
    ("analytic", "elbow", "up", "closest or positive or negative"),
    ("analytic", "limits", "wrap", "clamp or ignore"),
    ("analytic", "q7", float("nan"), "None (the start's q7) or a finite angle [rad]"),
    ("analytic", "q7_samples", -1, "an integer >= 0"),
    ("analytic", "psi", "up", "None (the start's arm angle) or a finite angle [rad]"),
    ("analytic", "psi_samples", 2.0, "an integer >= 0"),
    ("analytic", "backend", "gpu", "auto or numba or python"),
    ("restarts", "inner", 3, "the name of a registered solver other than 'restarts'"),
    ("restarts", "inner_params", ["bias"], "None or a dict of the inner solver's parameters"),
    ("restarts", "count", -1, "an integer >= 0"),
    ("restarts", "count", 2.5, "an integer >= 0"),
    ("restarts", "attempt_iters", 0, "an integer > 0"),
    ("restarts", "time_budget", 0.0, "> 0 [s] (inf for none)"),
    ("restarts", "reach_check", 1, "True or False"),
    ("restarts", "patience", -1, "an integer >= 0 (0 disables)"),
    ("restarts", "closest", 1, "True or False"),
    ("restarts", "collision_free", "no", "True or False"),
]

MINE = ["alt-jacobian", "analytic", "ccd", "dls", "dls-adaptive", "jacobian-inverse", "jacobian-transpose", "lm",
        "nullspace", "pinv", "qp", "restarts", "sdls"]


@pytest.mark.parametrize("name,key,value,valid", BAD)
def test_bad_parameter_value_names_the_parameter_and_its_range(name, key, value, valid):
    """make(name, key=bad) raises InputError (a ValueError): "solver 'x': key=value is invalid; valid: range"."""
    with pytest.raises(robots.InputError) as e:
        solvers.make(name, **{key: value})
    assert isinstance(e.value, ValueError)
    assert str(e.value) == f"solver {name!r}: {key}={value!r} is invalid; valid: {valid}"


def test_every_parameter_of_every_solver_has_a_bad_value_tested():
    """Each parameter of the iterative solvers appears in the table above (a shared one of the loop, the same
    Param object in every differential solver, once), so none is unchecked."""
    tested = {(n, k) for n, k, _, _ in BAD}
    shared = solvers.DifferentialSolver.PARAMS
    tested_shared = {k for n, k in tested if solvers.get_class(n).param_spec()[k] is shared.get(k)}
    for name in MINE:
        for key, p in solvers.get_class(name).param_spec().items():
            assert (name, key) in tested or (p is shared.get(key) and key in tested_shared), (name, key)
            assert p.valid and p.doc, (name, key)


def test_defaults_pass_their_own_checks():
    """Every default value satisfies its parameter's check."""
    for name in MINE:
        for key, p in solvers.get_class(name).param_spec().items():
            assert p.check(p.default), (name, key)


def test_unknown_parameter_lists_the_valid_ones():
    """An unknown parameter: the known ones and the nearest."""
    with pytest.raises(ValueError) as e:
        solvers.make("lm", bais=1e-3)
    assert str(e.value) == ("unknown parameter of solver 'lm': 'bais'; known: bias, chan_k, limits, max_step, "
                            "rot_weight, safeguard, variant; did you mean 'bias'?")


def test_unknown_solver_lists_the_valid_names():
    """An unknown solver name: every registered name and the nearest."""
    with pytest.raises(ValueError) as e:
        solvers.make("sdl")
    assert str(e.value) == f"unknown solver 'sdl'; known: {', '.join(solvers.names())}; did you mean 'sdls'?"


def test_cross_parameter_and_per_robot_checks():
    """dls-adaptive needs lambda_max < epsilon; nullspace gains of the wrong length fail at the solve, naming the robot."""
    with pytest.raises(robots.InputError) as e:
        solvers.make("dls-adaptive", lambda_max=0.2, epsilon=0.1)
    assert str(e.value) == "solver 'dls-adaptive': lambda_max=0.2 must be below epsilon=0.1 for the singular-value method"
    solvers.make("dls-adaptive", method="manipulability", lambda_max=0.2, epsilon=0.1)
    k = robots.load("panda").kinematics()
    with pytest.raises(robots.InputError) as e:
        solvers.make("nullspace", gains=[0.1, 0.5, 0.1]).solve(k, robots.Pose([0.3, 0.0, 0.5]), k.home)
    assert str(e.value) == "solver 'nullspace': gains has 3 values but robot 'panda' has 7 joints"


@pytest.mark.parametrize("spec,message", [
    ("dls(,)", "solver 'dls(,)': parameters are key=value, got ''"),
    ("dls()", "solver 'dls()': no parameters between the parentheses; write 'dls' for its defaults"),
    ("dls(damping=0.1),dls(damping=0.10)", "solvers 'dls(damping=0.1)' and 'dls(damping=0.10)' are the same solver "
                                           "with the same parameters; give it once"),
    ("dls,dls(damping=0.05)", "solvers 'dls' and 'dls(damping=0.05)' are the same solver with the same parameters; "
                              "give it once"),
])
def test_an_inline_solver_is_one_solver_under_one_name(spec, message):
    """dls(,) is no dls; the same solver with the same parameters (written apart, or its defaults) is not
    measured twice under two names."""
    from harness.cli.args import solver_tokens
    from harness.run import config

    with pytest.raises(InputError) as e:
        config.resolve_solvers(solver_tokens(spec))
    assert str(e.value) == message
    assert [s.label for s in config.resolve_solvers(["dls", "dls", "dls(damping=0.1)"])] == ["dls", "dls(damping=0.1)"]
