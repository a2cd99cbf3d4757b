import subprocess
import sys

import numpy as np
import pytest

from shoal import graph
from shoal.certify import center
from shoal.certify import feasibility as formation_feasibility
from shoal.errors import ScenarioError
from shoal.formation import (
    CallableFormation,
    figure_eight,
    formation_from_expressions,
    rotating_polygon,
)
from shoal.formation.expressions import ExpressionCompiler


def test_derived_velocity_and_acceleration_match_finite_differences():
    form = formation_from_expressions(
        3, ["r*sin(w*t + i) * exp(-0.1*t)", "t**2/(1+i)"], parameters={"r": 2.0, "w": 0.7}
    )
    t = np.array([0.3, 1.7, 4.0])
    h = 1e-5
    st = form.evaluate(t)
    fd_v = (form.evaluate(t + h).position - form.evaluate(t - h).position) / (2 * h)
    fd_a = (form.evaluate(t + h).velocity - form.evaluate(t - h).velocity) / (2 * h)
    assert np.allclose(st.velocity, fd_v, atol=1e-8)
    assert np.allclose(st.acceleration, fd_a, atol=1e-8)
    assert st.position.shape == (3, 3, 2)


def test_per_agent_parameter_stands_for_each_agents_value():
    form = formation_from_expressions(3, ["ox + t"], parameters={"ox": [1.0, 5.0, -2.0]})
    assert np.allclose(form.evaluate(2.0).position[:, 0], [3.0, 7.0, 0.0])
    with pytest.raises(
        ScenarioError, match=r"formation.parameters.ox: expected one number per agent \(3\)"
    ):
        formation_from_expressions(3, ["ox"], parameters={"ox": [1.0, 2.0]})


def test_figure_eight_breakpoints_are_the_switching_instants():
    bp = figure_eight().breakpoints(0.0, 60.0)
    expected = 2 * np.pi / (5 * 0.214) * np.arange(1, 11)
    assert np.allclose(bp, expected, rtol=0, atol=1e-12)


def test_switch_is_right_continuous_and_reference_selects_the_piece():
    form = figure_eight()
    tb = form.breakpoints(0.0, 10.0)[0]
    right = form.evaluate(tb + 1e-7).acceleration
    left = form.evaluate(tb - 1e-7).acceleration
    assert np.allclose(form.evaluate(tb).acceleration, right, atol=1e-6)
    assert np.allclose(
        form.evaluate(np.array([tb]), np.array([tb - 0.5])).acceleration[0], left, atol=1e-6
    )
    jump = np.abs(right - left).max()
    assert jump == pytest.approx(2 * 0.214**2 * 7.0, rel=1e-5)  # m_v' jumps by 2 w^2 r


@pytest.mark.parametrize(
    ("text", "reference"),
    [
        ("abs(t - 2)", lambda t: np.abs(t - 2)),
        ("min(t, 3 - t, 1)", lambda t: np.minimum(np.minimum(t, 3 - t), 1)),
        ("max(sin(t), 0)", lambda t: np.maximum(np.sin(t), 0)),
        (
            "piecewise(t < 1, t, t < 2, 2 - t, 0*t)",
            lambda t: np.where(t < 1, t, np.where(t < 2, 2 - t, 0)),
        ),
        ("piecewise(t >= 1 and t <= 2, 1, 0)", lambda t: ((t >= 1) & (t <= 2)).astype(float)),
        (
            "atan2(sin(t), cos(t)) + sqrt(t + 1) + log(t + 2) + tan(t / 10)",
            lambda t: (
                np.arctan2(np.sin(t), np.cos(t)) + np.sqrt(t + 1) + np.log(t + 2) + np.tan(t / 10)
            ),
        ),
        ("e**(-t) + pi", lambda t: np.exp(-t) + np.pi),
    ],
)
def test_expression_values(text, reference):
    form = formation_from_expressions(1, [text])
    t = np.array([0.25, 0.9, 1.5, 2.5, 3.3])
    assert np.allclose(form.evaluate(t).position[:, 0, 0], reference(t), atol=1e-12)


def test_abs_breakpoint_found():
    form = formation_from_expressions(2, ["abs(t - 2*i)"])
    assert np.allclose(form.breakpoints(0, 10), [2.0, 4.0], atol=1e-12)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("__import__('os').system('touch /tmp/x')", "only plain function calls"),
        ("__import__('os')", "not allowed"),
        ("().__class__", "attribute access"),
        ("t.real", "attribute access"),
        ("[t][0]", "subscript"),
        ("lambda: 1", "lambda"),
        ("[x for x in t]", "comprehension"),
        ("'abc'", "str constant"),
        ("__t", "not allowed"),
        ("9**9**9**9", "constant too large"),
        ("1e999", "not finite"),
        ("foo(t)", "unknown function 'foo'"),
        ("r*t", "unknown name 'r'"),
        ("sin(t, 2)", "exactly one argument"),
        ("sin", "without arguments"),
        ("t if t else 1", "if-expression"),
        ("(t := 1)", "assignment"),
        ("t < 1", "condition is not a value"),
        ("t +", "syntax error"),
        ("sin(" * 60 + "t" + ")" * 60, "nested deeper"),
        ("+".join(["t"] * 700), "more than"),
        ("t" * 3000, "longer than"),
        ("sin(x=t)", "keyword"),
        ("t % 2", "time-dependent"),
    ],
)
def test_rejected_expressions(text, message):
    with pytest.raises(ScenarioError, match=message) as info:
        ExpressionCompiler().compile(text, "formation.position[0]")
    assert str(info.value).startswith("formation.position[0]: ")


def test_error_quotes_the_expression_and_points_at_the_token():
    with pytest.raises(ScenarioError) as info:
        ExpressionCompiler().compile("2*t + foo(t)", "formation.position[1]")
    assert "'2*t + foo(t)'" in str(info.value) and "column 7" in str(info.value)


def test_malicious_expression_runs_nothing(tmp_path):
    marker = tmp_path / "pwned"
    code = (
        "from shoal.formation import formation_from_expressions\n"
        "from shoal.errors import ScenarioError\n"
        "import sys\n"
        f"for text in [\"__import__('os').system('touch {marker}')\", \"open('{marker}', 'w')\",\n"
        f'             "exec(\'open(\\"{marker}\\", \\"w\\")\')", "eval(\'1\')", "9**9**9**9"]:\n'
        "    try:\n"
        "        formation_from_expressions(2, [text])\n"
        "        sys.exit(3)\n"
        "    except ScenarioError:\n"
        "        pass\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True, timeout=60)
    assert not marker.exists()


def test_callable_formation_feeds_the_same_theory():
    def func(t):
        phase = np.arange(4)[None, :, None] + np.zeros((1, 1, 2))
        tt = t[:, None, None]
        return np.sin(tt + phase), np.cos(tt + phase), -np.sin(tt + phase)

    form = CallableFormation(func, 4, 2)
    rep = formation_feasibility.feasibility(form, graph.cycle(4), 20)
    assert rep.feasible and rep.max_residual < 1e-9
    expr = formation_from_expressions(4, ["sin(t + i - 1)", "sin(t + i - 1)"])
    t = np.linspace(0, 5, 11)
    u = graph.cycle(4).left_null_vector()
    x0 = np.ones((4, 2))
    a = center.formation_center(t, x0, x0, form, [-1, -1], u)
    b = center.formation_center(t, x0, x0, expr, [-1, -1], u)
    assert np.allclose(a[0], b[0], atol=1e-12) and np.allclose(a[1], b[1], atol=1e-12)


def test_rotating_polygon_is_regular():
    pos = rotating_polygon(6, 3.0, 0.2).evaluate(4.0).position
    d = np.linalg.norm(pos - np.roll(pos, 1, axis=0), axis=1)
    assert np.allclose(d, 3.0)  # hexagon side = circumradius
