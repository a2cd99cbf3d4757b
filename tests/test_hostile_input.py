"""Hostile input (issue 10): every class ends in a ScenarioError naming the key, or, on the
command line, in one line on stderr with exit code 2 and no traceback."""

import subprocess
import sys

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import shoal
from shoal.errors import ScenarioError
from shoal.formation import formation_from_expressions
from shoal.formation.building import check_formation_values
from shoal.scenario.load import build_scenario, packaged_text, parse_scenario

SHOAL = [sys.executable, "-m", "shoal.cli"]
BASE = packaged_text("paper-sim1")
POSITION = BASE[BASE.index("position = [") : BASE.index("velocity = [")]
VELOCITY = BASE[BASE.index("velocity = [") : BASE.index("[gains]")]


def edit(old, new, text=BASE):
    assert old in text, old
    return text.replace(old, new, 1)


def with_position(expr):
    """paper-sim1 with m_x = expr on the first axis (velocities derived)."""
    return edit(VELOCITY, "\n", edit(POSITION, f'position = ["{expr}", "r*sin(w*t)"]\n'))


def refused(text):
    """The ScenarioError that loading and designing ``text`` raises."""
    with pytest.raises(ScenarioError) as info:
        shoal.design(parse_scenario(text))
    return info.value


# ------------------------------------------------------------------ expressions
@pytest.mark.parametrize(
    ("expr", "message"),
    [
        ("sqrt(-1)", "complex"),
        ("log(-1)", "complex"),
        ("(-8)**(1/3)", "complex"),
        ("asin(2)", "complex"),
        ("sqrt(-i)", "complex"),
        # sympy cannot tell these are not real (is_extended_real is None): found by the
        # property below, they crashed in a min's switch or warned in evaluation
        ("(-8)**pi", "complex"),
        ("min(pi, (-8)**pi)", "complex"),
        ("min(t, (-8)**pi)", "complex"),
        ("1/0.0", "division by zero"),
        ("r/(w - w)", "division by zero"),
        ("log(0)", "infinite"),
        ("tan(pi/2)", "infinite"),
        ("i % 0.0", "modulo by zero"),
        ("(t+1)**(10**10)", "expression growth"),
        ("t**(-100)", "expression growth"),
        ("sqrt(t - 10)", "not finite at t = 0"),
        ("exp(exp(t))", "beyond 1e+11"),
        ("1/(t - 30)", "at t = 30"),
        ("sqrt(t**2)", "Dirac delta"),  # sympy's own |t|: found by the property below
        ("2*sqrt((t - 1)**2)", "Dirac delta"),
        ("tan(atan2(t, 0))", "infinite"),
        ("t + exp(10**10) % 3", "constant too large"),  # sympy kept it exact: minutes
        ("sinh(1e308)*t", "constant too large"),
    ],
)
def test_expressions_that_are_not_finite_real_values_are_refused(expr, message):
    err = refused(with_position(expr))
    assert err.where == "formation.position[0]"
    assert message in err.what


def test_a_formation_that_leaves_the_real_line_later_is_found_by_design():
    # finite at t = 0, NaN from t = 40 on: the scan of [0, T] names the time
    f = formation_from_expressions(3, ["sqrt(40 - t)", "0"])
    with pytest.raises(
        ScenarioError, match=r"m_x is not a finite real number at t = 4\d\.\d* s for agent 1"
    ):
        check_formation_values(f, 60.0)
    check_formation_values(f, 39.0)  # the same formation on a shorter span is fine


def test_parameter_names_that_shadow_or_collide():
    # a parameter named like a numpy function used by the generated code (piecewise ->
    # numpy.select) is an ordinary name
    text = edit(
        "parameters = { r = 7.0, w = 0.214 }",
        "parameters = { r = 7.0, w = 0.214, select = 2.0, where = 0.5 }",
        with_position("piecewise(t < 30, select*t, where*t)"),
    )
    sc = parse_scenario(text)
    m = sc.formation.evaluate(np.array([10.0, 50.0])).position[:, 0, 0]
    assert m.tolist() == pytest.approx([20.0, 25.0])
    # fullwidth 'ａ' is 'a' to the expression parser: two names would be one
    text = edit(
        "parameters = { r = 7.0, w = 0.214 }",
        'parameters = { r = 7.0, w = 0.214, a = 1.0, "ａ" = 2.0 }',
        with_position("a*t"),
    )
    err = refused(text)
    assert err.where == "formation.parameters.ａ" and "NFKC" in err.what


# ------------------------------------------------------------------ numbers and sizes
@pytest.mark.parametrize(
    ("old", "new", "where", "message"),
    [
        ("duration = 60.0", "duration = 1e12", "simulation.duration", "less than or equal"),
        ("dt = 0.01\noutput_dt = 0.05", "dt = 1e-300", "simulation.dt", "steps"),
        ("dt = 0.01\noutput_dt = 0.05", "dt = 5e-324", "simulation.dt", "steps"),
        ("duration = 60.0", 'duration = "60"', "simulation.duration", "valid number"),
        ("agents = 5", 'agents = "5"', "topology.agents", "valid integer"),
        ("agents = 5", "agents = 5.0", "topology.agents", "valid integer"),
        ("agents = 5", "agents = 9223372036854775807", "topology.agents", "less than or equal"),
        ("agents = 5", "agents = 5\nweight = 1e308", "topology.weight", "less than or equal"),
        ("K1 = [-2.0, -1.2]", "K1 = [-2.0, -1.2]\nK2 = [1e308, 1e308]", "gains.K2", "at most"),
        ("K1 = [-2.0, -1.2]", "K1 = [-1e300, -1.2]", "gains.K1", "at most"),
        ("[[0.16, 0.07]", "[[1e308, 0.07]", "initial.position[0]", "at most"),
        ("[[0.03, 0.03]", "[[0.03, -1e10]", "initial.velocity[0]", "at most"),
    ],
)
def test_extreme_numbers_and_strings_are_refused(old, new, where, message):
    err = refused(edit(old, new))
    assert err.where == where
    assert message in err.what


def test_work_too_large_is_refused_before_it_is_allocated():
    complete = edit('kind = "cycle"', 'kind = "complete"', edit("agents = 5", "agents = 100000"))
    err = refused(complete)
    assert err.where == "topology.agents" and "9999900000 edges" in err.what
    dense = edit('kind = "cycle"', 'kind = "random"', edit("agents = 5", "agents = 100000"))
    err = refused(edit("agents = 100000", "agents = 100000\nmean_in_degree = 5000.0", dense))
    assert err.where == "topology.mean_in_degree" and "edges" in err.what
    steps = edit("agents = 5", "agents = 50000", edit("duration = 60.0", "duration = 1e5"))
    err = refused(steps)
    assert err.where == "simulation.duration" and "agent-steps" in err.what
    with pytest.raises(ScenarioError, match="at most 2000000 agents"):
        shoal.Topology.from_edges([[1, 10**12, 1.0]])


@pytest.mark.parametrize(
    ("text", "where"),
    [
        (
            edit('kind = "cycle"', 'kind = "random"', edit("agents = 5", "agents = 5\nseed = -1")),
            "topology.seed",
        ),
        (
            edit("position = [[0.16", "random = { seed = -3 }\n#", edit("velocity = [[0.03", "#")),
            "initial.random.seed",
        ),
        (
            BASE + '[vehicle]\nmodel = "auv3dof"\nparameters = "remus100"\n[environment]\n'
            "current = { speed = 0.3, direction = 45.0, gauss_markov = "
            "{ mu = 0.005, sigma = 0.01, seed = -1 } }\n",
            "environment.current.gauss_markov.seed",
        ),
    ],
)
def test_negative_seeds_are_refused(text, where):
    err = refused(text)
    assert err.where == where and "greater than or equal to 0" in err.what


@pytest.mark.parametrize("dimension", [1, 3])
def test_an_auv_fleet_is_planar(dimension):
    text = edit("dimension = 2", f"dimension = {dimension}") + (
        '[vehicle]\nmodel = "auv3dof"\nparameters = "remus100"\n'
    )
    err = refused(text)
    assert err.where == "dimension" and "horizontal plane" in err.what


def test_a_single_agent_is_designed_and_simulated():
    text = (
        'name = "one"\n[topology]\nkind = "path"\nagents = 1\n[formation]\n'
        'position = ["cos(t)", "sin(t)"]\n[gains]\nK1 = [-2.0, -1.2]\n[initial]\n'
        "position = [[0.0, 0.0]]\nvelocity = [[0.0, 0.0]]\n[simulation]\nduration = 20.0\n"
    )
    sc = parse_scenario(text)
    cert = shoal.design(sc)
    assert cert.ok and cert.K2.tolist() == [0.0, 0.0]
    ds = shoal.simulate(sc, certificate=cert)
    # alone, the agent is its own centre (E = 0 by definition), and its error to the
    # formation point, x - m = c(t), obeys the centre modes -0.6 +- 1.28j: from
    # |e(0)| = |(0, 0) - (1, 0)| = 1 it decays like e^{-0.6 t}, about 1e-5 at t = 20 s
    gap = np.linalg.norm((ds.position - ds.formation_position).values[:, 0], axis=-1)
    assert gap[0] == pytest.approx(1.0)
    assert 1e-7 < gap[-1] < 1e-4
    # E compares the run with the Lemma-5 centre: what is left is RK4's error, O(dt^4)
    assert np.abs(ds.formation_error.values).max() < 1e-8


def test_toml_nested_too_deep_and_a_sweep_base_that_is_not_toml(tmp_path):
    err = refused("a = " + "[" * 100_000 + "]" * 100_000 + "\n")
    assert "nested too deeply" in err.what
    from shoal.sweep.spec import load_sweep

    (tmp_path / "base.toml").write_text("this is = not [toml\n")
    (tmp_path / "s.toml").write_text('base = "base.toml"\n[vary]\n"gains.K1" = [[-2.0, -1.2]]\n')
    with pytest.raises(ScenarioError) as info:
        load_sweep(tmp_path / "s.toml")
    assert info.value.where == "base" and "invalid TOML" in info.value.what


# ------------------------------------------------------------------ the command line
def cli(*args, cwd=None, env=None):
    return subprocess.run(
        [*SHOAL, *args], capture_output=True, text=True, timeout=120, cwd=cwd, env=env
    )


@pytest.mark.parametrize(
    ("text", "where"),
    [
        (with_position("sqrt(-1)"), "formation.position[0]"),
        (with_position("1/0.0"), "formation.position[0]"),
        (with_position("(t+1)**(10**10)"), "formation.position[0]"),
        (edit("dt = 0.01\noutput_dt = 0.05", "dt = 5e-324"), "simulation.dt"),
        (edit("[[0.16, 0.07]", "[[1e308, 0.07]"), "initial.position[0]"),
        ("a = " + "[" * 100_000 + "]" * 100_000 + "\n", "s.toml"),
        (with_position("sqrt(t - 10)"), "formation.position[0]"),
    ],
)
def test_cli_hostile_scenarios_one_line_exit_2(tmp_path, text, where):
    (tmp_path / "s.toml").write_text(text, encoding="utf-8")
    for args in (["design", "s.toml"], ["simulate", "s.toml", "-o", "out"]):
        proc = cli(*args, cwd=tmp_path)
        assert proc.returncode == 2, proc.stderr
        lines = proc.stderr.strip().splitlines()
        assert len(lines) == 1 and where in lines[0], proc.stderr  # no numpy warning before it
        assert "Traceback" not in proc.stderr + proc.stdout
        assert not (tmp_path / "out").exists()


def test_cli_scenario_text_is_shown_inert(tmp_path):
    name = 'name = "[bold red]x[/] \\u001b[31m $\\\\alpha$"'
    (tmp_path / "s.toml").write_text(edit('name = "paper-sim1"', name), encoding="utf-8")
    proc = cli("design", "s.toml", cwd=tmp_path)
    assert proc.returncode == 0
    assert "\x1b" not in proc.stdout + proc.stderr  # the ESC byte never reaches the terminal
    assert "[bold red]x[/]" in proc.stdout and "\\x1b[31m" in proc.stdout
    proc = cli("simulate", "s.toml", "-o", "out", cwd=tmp_path)
    assert proc.returncode == 0 and proc.stderr == "", proc.stderr  # figures draw the name
    assert "\x1b" not in proc.stdout and "[bold red]x[/]" in proc.stdout
    # a key is shown the same way in an error
    (tmp_path / "k.toml").write_text(BASE + '"\\u001b[2J[blink]k" = 1\n', encoding="utf-8")
    proc = cli("design", "k.toml", cwd=tmp_path)
    assert proc.returncode == 2 and "\x1b" not in proc.stderr
    assert "simulation.\\x1b[2J[blink]k: unknown key" in proc.stderr


def test_cli_an_unexpected_failure_is_one_line(tmp_path):
    # a bug (here, a plot module that cannot import) must not print a traceback
    (tmp_path / "sitecustomize.py").write_text(
        "import sys\nsys.modules['shoal.output.plots'] = None\n", encoding="utf-8"
    )
    import os

    env = {**os.environ, "PYTHONPATH": str(tmp_path)}
    proc = cli("plot", "nothing.nc", "-o", "figs", cwd=tmp_path, env=env)
    assert proc.returncode == 70, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "internal error" in lines[0] and "ModuleNotFoundError" in lines[0]


# ------------------------------------------------------------------ properties
NAMES = ["t", "i", "N", "pi", "e", "r", "w"]
FUNCTIONS = ["sin", "cos", "tan", "asin", "acos", "atan", "sinh", "cosh", "tanh", "exp"]
FUNCTIONS += ["log", "sqrt", "abs", "sign"]
NUMBERS = ["0", "0.0", "1", "-1", "2", "0.5", "1e308", "1e-320", "10**10", "(-8)", "1e300"]


def expressions():
    leaf = st.sampled_from(NAMES + NUMBERS)

    def extend(inner):
        return st.one_of(
            st.tuples(inner, st.sampled_from(["+", "-", "*", "/", "**", "%"]), inner).map(
                lambda p: f"({p[0]} {p[1]} {p[2]})"
            ),
            st.tuples(st.sampled_from(FUNCTIONS), inner).map(lambda p: f"{p[0]}({p[1]})"),
            st.tuples(st.sampled_from(["min", "max", "atan2"]), inner, inner).map(
                lambda p: f"{p[0]}({p[1]}, {p[2]})"
            ),
            st.tuples(inner, st.sampled_from(["<", ">="]), inner, inner, inner).map(
                lambda p: f"piecewise({p[0]} {p[1]} {p[2]}, {p[3]}, {p[4]})"
            ),
        )

    return st.recursive(leaf, extend, max_leaves=8)


@pytest.mark.filterwarnings("error")  # nothing complex is silently dropped
@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(expressions())
def test_property_any_expression_builds_or_is_refused_with_its_key(expr):
    try:
        f = formation_from_expressions(
            3, [expr, "t"], parameters={"r": 2.0, "w": 0.3}, where="formation"
        )
        check_formation_values(f, 10.0, samples=101)
    except ScenarioError as exc:
        assert exc.where.startswith("formation.")
        return
    state = f.evaluate(np.linspace(0.0, 10.0, 11))
    for values in (state.position, state.velocity, state.acceleration):
        assert np.all(np.isfinite(values)) and np.abs(values).max() <= 1e11


SCALARS = st.one_of(
    st.integers(min_value=-(2**70), max_value=2**70),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=4),
    st.booleans(),
    st.lists(st.floats(-1e3, 1e3), max_size=3),
)
FIELDS = [
    ("topology", "agents"),
    ("topology", "weight"),
    ("simulation", "duration"),
    ("simulation", "dt"),
    ("simulation", "output_dt"),
    ("gains", "K1"),
    ("gains", "K2"),
    ("formation", "parameters"),
    ("initial", "position"),
    (None, "dimension"),
    (None, "name"),
]


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.sampled_from(FIELDS), SCALARS)
def test_property_any_scenario_value_builds_or_is_refused_with_its_key(field, value):
    import tomllib

    data = tomllib.loads(BASE)
    section, key = field
    (data if section is None else data[section])[key] = value
    try:
        sc = build_scenario(data)
        shoal.design(sc)
    except ScenarioError as exc:
        # the error names the key path it is about (or a key inside it)
        assert exc.where.split(".")[0].split("[")[0] in {
            section or key,
            "formation",
            "initial",
            "simulation",
            "gains",
            "topology",
        }, exc.where


# ------------------------------------------------------------------ the Python API
def engine_call(**change):
    from shoal.sim import run

    sc = shoal.load_scenario("paper-sim1")
    from shoal.sim import Fleet

    fleet = {
        "topology": sc.topology,
        "K1": sc.gains.K1,
        "K2": np.array([0.3416, 0.733]),
        "initial_position": sc.initial_position,
        "initial_velocity": sc.initial_velocity,
    }
    steps = {"formation": sc.formation, "duration": 1.0, "dt": 0.01, "output_dt": 0.05}
    fleet.update({k: v for k, v in change.items() if k in fleet or k in ("vehicle", "weights")})
    steps.update({k: v for k, v in change.items() if k in steps or k in ("channel", "integrator")})
    return run(Fleet(**fleet), **steps)


@pytest.mark.parametrize(
    ("change", "name", "message"),
    [
        ({"dt": 0.0}, "dt", "> 0"),
        ({"dt": float("nan")}, "dt", "finite"),
        ({"dt": None}, "dt", "number of seconds"),
        ({"dt": "0.01"}, "dt", "number of seconds"),
        ({"duration": -1.0}, "duration", "> 0"),
        ({"duration": float("inf")}, "duration", "finite"),
        ({"output_dt": 0.015}, "output_dt", "whole multiple"),
        ({"dt": 1e-300}, "dt", "steps"),
        ({"integrator": "euler"}, "integrator", "unknown integrator"),
        ({"topology": None}, "topology", "Topology"),
        ({"initial_position": None}, "initial_position", "array of numbers"),
        ({"initial_position": np.zeros((4, 2))}, "initial_position", "5 agents"),
        ({"initial_position": np.zeros((0, 5, 2))}, "initial_position", "empty batch"),
        ({"initial_position": np.full((5, 2), np.nan)}, "initial_position", "finite"),
        ({"initial_velocity": np.full((5, 2), np.inf)}, "initial_velocity", "finite"),
        (
            {"initial_position": np.zeros((2, 5, 2)), "initial_velocity": np.zeros((3, 5, 2))},
            "initial_velocity",
            "does not match",
        ),
        (
            {"initial_position": np.zeros((5, 1)), "initial_velocity": np.zeros((5, 1))},
            "formation",
            "2 axes",
        ),
        ({"K1": [-2.0]}, "K1", "shape"),
        ({"K2": [np.nan, 1.0]}, "K2", "finite"),
        ({"K2": [1e300, 1.0]}, "K2", "magnitude"),
        ({"weights": np.full(5, -1.0)}, "weights", ">= 0"),
        ({"weights": np.ones(4)}, "weights", "shape"),
    ],
)
def test_engine_arguments_are_checked_by_name(change, name, message):
    with pytest.raises(ScenarioError) as info:
        engine_call(**change)
    assert info.value.where == name, info.value
    assert message in info.value.what


def test_engine_takes_weights_shaped_by_edges():
    # (edges,) is one of the documented shapes: the same run as the topology's own weights
    sc = shoal.load_scenario("paper-sim1")
    own = engine_call()
    given_weights = engine_call(weights=sc.topology.edges[2].copy())
    assert np.array_equal(own.position, given_weights.position)
    doubled = engine_call(weights=2.0 * sc.topology.edges[2])
    assert not np.allclose(own.position[-1], doubled.position[-1])


def test_breakpoint_density_and_scan_length_are_refused_up_front():
    # 1000 agents, each switching 100/pi times a second for 60 s: 1.9e6 breakpoints, each
    # an integrator step for the whole fleet
    f = formation_from_expressions(1000, ["sign(sin(100*t + i))", "0"])
    with pytest.raises(ScenarioError, match=r"switches 19\d{5} times on \[0, 60\] s"):
        f.breakpoints(0.0, 60.0)
    assert 1000 < f.breakpoints(0.0, 1.0).size < 40_000  # a short span is fine
    # a formation with switches over 9e5 s would be scanned at 1.8e8 times
    long = edit("duration = 60.0", "duration = 900000.0", with_position("abs(sin(t))"))
    err = refused(edit("dt = 0.01\noutput_dt = 0.05", "dt = 1.0", long))
    assert err.where == "simulation.duration" and "scanned for its breakpoints" in err.what
