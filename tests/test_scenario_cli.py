import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import shoal
from shoal.errors import ScenarioError
from shoal.scenario.load import packaged_text

SHOAL = [sys.executable, "-m", "shoal.cli"]


def run(*args, cwd=None):
    return subprocess.run([*SHOAL, *args], capture_output=True, text=True, timeout=120, cwd=cwd)


def test_packaged_scenarios_all_load():
    names = shoal.packaged_names()
    assert {"paper-sim1", "paper-sim2", "paper-sim3"} <= set(names)
    assert {f"paper-sim{k}-as-printed" for k in (1, 2, 3)} <= set(names)
    for name in names:
        sc = shoal.load_scenario(name)
        assert sc.n_agents == 5 and sc.initial_position.shape == (5, 2)


@pytest.mark.parametrize("name", ["paper-sim1", "paper-sim2", "paper-sim3"])
def test_corrected_paper_scenarios_are_feasible_and_stable(name):
    cert = shoal.design(shoal.load_scenario(name))
    assert cert.ok and cert.feasibility.method == "symbolic"
    assert cert.stability.stable and cert.stability.max_real_part.max() < -0.4


def test_as_printed_paper_scenarios_fail_with_evidence():
    s1 = shoal.design(shoal.load_scenario("paper-sim1-as-printed"))
    assert not s1.feasibility.feasible and s1.stability.stable
    # independent route: delta_i = m_vX - m_xX' = w r (2 sin(phi_i) - 1) g_i written by hand,
    # sampled on the same final window along the cycle's edges (agent i hears i-1)
    w, r = 0.214, 7.0
    t = np.linspace(45.0, 60.0, 2001)[:, None]
    i = np.arange(1, 6)[None, :]
    phi = w * t + 2 * np.pi * (i - 1) / 5
    g = np.sign(np.sin(w * t / 2 + np.pi * (i - 1) / 5))
    delta = w * r * (2 * np.sin(phi) - 1) * g
    by_hand = np.abs(delta - np.roll(delta, 1, axis=1)).max()
    assert s1.feasibility.max_residual == pytest.approx(by_hand, rel=1e-9)
    assert s1.feasibility.max_residual > 7.0
    s2 = shoal.design(shoal.load_scenario("paper-sim2-as-printed"))
    assert s2.feasibility.feasible and not s2.stability.stable
    assert s2.stability.max_real_part.max() == pytest.approx(0.4085, abs=1e-4)
    assert any("diverges" in w for w in s2.warnings)
    s3 = shoal.design(shoal.load_scenario("paper-sim3-as-printed"))
    assert not s3.feasibility.feasible
    assert s3.feasibility.peak_residual == pytest.approx(17.6, abs=0.05)


def test_design_json_contract_and_exit_code_zero():
    proc = run("design", "paper-sim1", "--json")
    assert proc.returncode == 0, proc.stderr
    d = json.loads(proc.stdout)
    assert d["topology"]["has_spanning_tree"] is True
    assert d["topology"]["roots"] == [1, 2, 3, 4, 5]
    assert d["topology"]["re_lambda2"] == pytest.approx(0.690983, abs=1e-6)
    assert len(d["topology"]["eigenvalues"]) == 5 and np.allclose(
        d["topology"]["left_eigenvector"], 0.2, atol=1e-15
    )
    assert np.round(d["gains"]["K2"], 4).tolist() == [0.3416, 0.733]
    assert d["gains"]["K2_source"] == "theorem2"
    assert np.allclose(d["gains"]["center_modes"], [[-0.6, 1.2806248], [-0.6, -1.2806248]])
    assert d["feasibility"]["feasible"] is True and d["feasibility"]["worst"] is None
    assert d["stability"]["stable"] is True and len(d["stability"]["per_eigenvalue"]) == 4
    assert d["stability"]["max_real_part"] < 0


@pytest.mark.parametrize(
    "name", ["paper-sim1-as-printed", "paper-sim2-as-printed", "paper-sim3-as-printed"]
)
def test_design_exits_one_for_a_failed_condition(name):
    proc = run("design", name)
    assert proc.returncode == 1
    # the verdict on stdout, the failed condition on stderr (one unwrapped line each)
    assert "NOT achievable" in proc.stdout and "fails:" in proc.stderr
    assert "Traceback" not in proc.stderr


BASE = packaged_text("paper-sim1")


def variant(old, new):
    assert old in BASE, old
    return BASE.replace(old, new, 1)


BAD = [
    (variant('kind = "cycle"', 'kind = "ring"'), "topology.kind"),
    (variant("agents = 5", "agents = 0"), "topology.agents"),
    (variant("agents = 5", 'agents = 5\ncolour = "red"'), "topology.colour: unknown key"),
    (
        variant(
            'kind = "cycle"      # Figure 5: directed 5-cycle, agent i hears agent i-1\nagents = 5',
            'kind = "edges"\nagents = 5\nedges = [[1, 2, 1.0], [2, 9, 1.0]]',
        ),
        "topology.edges[1]: receiver id 9 out of range",
    ),
    (
        variant(
            'kind = "cycle"      # Figure 5: directed 5-cycle, agent i hears agent i-1\nagents = 5',
            'kind = "edges"\nedges = [[1, 2], [1, 2]]',
        ),
        "topology.edges[1]: duplicate edge",
    ),
    (
        variant(
            'kind = "cycle"      # Figure 5: directed 5-cycle, agent i hears agent i-1\nagents = 5',
            'kind = "adjacency"\nadjacency = [[0, 1], [1, 0, 0]]',
        ),
        "topology.adjacency[1]",
    ),
    (
        variant(
            'kind = "cycle"      # Figure 5: directed 5-cycle, agent i hears agent i-1\nagents = 5',
            'kind = "adjacency"\nadjacency = [[0, -1], [1, 0]]',
        ),
        "topology.adjacency[0][1]: weight must be >= 0",
    ),
    (
        variant(
            'kind = "cycle"      # Figure 5: directed 5-cycle, agent i hears agent i-1\nagents = 5',
            'kind = "adjacency"\nadjacency = [[1, 1], [1, 0]]',
        ),
        "self-loop",
    ),
    (
        variant(
            'kind = "cycle"      # Figure 5: directed 5-cycle, agent i hears agent i-1\nagents = 5',
            'kind = "adjacency"\nagents = 3\nadjacency = [[0, 1], [1, 0]]',
        ),
        "topology.agents",
    ),
    (variant("r = 7.0", "r = 7.0, i = 2.0"), "formation.parameters.i"),
    (
        variant('r*sin(w*t + 2*pi*(i-1)/N)"]\nvelocity', 'r*os.sin(t)"]\nvelocity'),
        "formation.position[1]: attribute access",
    ),
    (
        variant(
            'r*sin(w*t + 2*pi*(i-1)/N)"]\nvelocity',
            "__import__('os').system('touch /tmp/shoal-pwned')\"]\nvelocity",
        ),
        "formation.position[1]",
    ),
    (
        variant('"w*r*cos(w*t + 2*pi*(i-1)/N)"]', '"w*r*cos(w*t + 2*pi*(i-1)/N)", "0"]'),
        "formation.velocity",
    ),
    (variant("K1 = [-2.0, -1.2]", "K1 = [-2.0]"), "gains.K1"),
    (
        variant("K1 = [-2.0, -1.2]", 'center_modes = ["1+2j", "3j"]'),
        "gains.center_modes: complex modes must be a conjugate pair",
    ),
    (variant("K1 = [-2.0, -1.2]", 'center_modes = ["abc", "1"]'), "gains.center_modes[0]"),
    (variant("K1 = [-2.0, -1.2]", "K1 = [-2.0, -1.2]\nK2 = [1, 2, 3]"), "gains.K2"),
    (variant("[0.16, 0.07], ", ""), "initial.position: expected 5 rows"),
    (variant("[0.16, 0.07]", "[0.16, 0.07, 1.0]"), "initial.position[0]: expected 2 numbers"),
    (variant("[0.16, 0.07]", "[nan, 0.07]"), "initial.position[0]: expected finite"),
    (variant("dt = 0.01", "dt = 0.0"), "simulation.dt: must be > 0"),
    (variant("dt = 0.01", "dt = -0.1"), "simulation.dt: must be > 0"),
    (variant("dt = 0.01", "dt = 100.0"), "simulation.dt: must not exceed duration"),
    (
        variant("output_dt = 0.05", "output_dt = 0.015"),
        "simulation.output_dt: must be a whole multiple of dt",
    ),
    (variant("duration = 60.0", "duration = -1.0"), "simulation.duration"),
    (variant("dimension = 2", "dimension = 7"), "dimension"),
    (variant('name = "paper-sim1"', ""), "name: required key is missing"),
    (BASE + "\n[extra]\nx = 1\n", "extra: unknown key"),
    ("name = \n", "invalid TOML"),
]


@pytest.mark.parametrize(("text", "where"), BAD, ids=[w for _, w in BAD])
def test_bad_scenario_input_is_a_scenario_error_naming_the_key(text, where):
    with pytest.raises(ScenarioError) as info:
        shoal.parse_scenario(text)
    assert where in str(info.value)


@pytest.mark.parametrize(
    ("text", "where"), [*BAD[::4], BAD[11]], ids=[w for _, w in [*BAD[::4], BAD[11]]]
)
def test_cli_bad_input_exit_2_one_line_no_traceback(tmp_path, text, where):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    proc = run("design", str(path))
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr and proc.stdout == ""
    assert where in " ".join(proc.stderr.split())
    assert len(proc.stderr.strip().splitlines()) <= 2
    assert not Path("/tmp/shoal-pwned").exists()


def test_cli_unknown_scenario_name_and_missing_file():
    proc = run("design", "no-such-thing")
    assert proc.returncode == 2 and "packaged" in proc.stderr and "Traceback" not in proc.stderr
    proc = run("design", "missing/file.toml")
    assert proc.returncode == 2 and "no such scenario file" in proc.stderr


def test_center_modes_in_a_file_give_k1(tmp_path):
    text = variant(
        "K1 = [-2.0, -1.2]",
        'center_modes = ["-0.6+1.2806248474865698j", "-0.6-1.2806248474865698j"]',
    )
    sc = shoal.parse_scenario(text)
    assert np.allclose(sc.gains.K1, [-2.0, -1.2]) and sc.gains.K1_source == "center_modes"


def test_random_initial_and_shape_formation():
    text = variant(
        "[initial]\n", "[initial]\nrandom = { seed = 3, scale = 2.0, scale_by_index = true }\n"
    )
    text = text.replace(
        text[text.index("# docs/theory.md §6: minus") : text.index("[simulation]")], "\n"
    )
    text = text.replace(
        text[text.index("parameters = { r = 7.0") : text.index("[gains]")],
        'shape = "figure_eight"\nparameters = { radius = 7.0, omega = 0.214 }\n\n',
    )
    sc = shoal.parse_scenario(text)
    assert sc.initial_position.shape == (5, 2)
    assert np.all(sc.initial_position[4] <= 10.0) and np.all(sc.initial_position >= 0)
    assert shoal.design(sc).ok


def test_two_root_components_reported_by_design(tmp_path):
    text = variant(
        'kind = "cycle"      # Figure 5: directed 5-cycle, agent i hears agent i-1\nagents = 5',
        'kind = "edges"\nagents = 5\nedges = [[1, 3], [2, 4], [4, 5]]',
    )
    path = tmp_path / "split.toml"
    path.write_text(text)
    proc = run("design", str(path), "--json")
    assert proc.returncode == 1
    d = json.loads(proc.stdout)
    assert d["topology"]["has_spanning_tree"] is False
    assert d["topology"]["root_components"] == [[1], [2]]
    assert "no spanning tree" in d["failures"][0]
