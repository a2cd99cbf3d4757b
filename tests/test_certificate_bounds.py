"""Every certificate counts its work before it starts and refuses past its bound.

The first-order hold's root scan, the TDMA round's monodromy (sized by edges, not only
agents) and the gain search count their evaluations with :mod:`shoal.certify.cost`;
what would not fit is refused up front with the size and the figure, and the rest of the
design still answers. The cost model's figures against measured times are a benchmark
(``benchmarks/bench_certificate_cost.py``), not a timed test.
"""

import json
import subprocess
import sys

import numpy as np
import pytest

import shoal
from shoal import graph
from shoal.certify.cost import (
    ROUND_SECONDS,
    SCAN_SECONDS,
    evaluation_seconds,
    monodromy_size,
    round_seconds,
)
from shoal.certify.delay_roots import COLLOCATION_POINTS
from shoal.certify.delay_spectrum import delay_systems, spectrum_margin
from shoal.certify.gain_search import search_gains
from shoal.channels.delay import Delay
from shoal.errors import ScenarioError, WorkBoundError
from shoal.scenario.load import build_scenario

K1 = np.array([-0.04, -0.4])
K2 = np.array([1.0, 1.5])


def scenario(n, topology, channel):
    return {
        "name": "bounded",
        "topology": topology,
        "formation": {
            "parameters": {"r": 5.0},
            "position": [f"r*cos(2*pi*i/{n})", f"r*sin(2*pi*i/{n})"],
        },
        "channel": channel,
        "simulation": {"duration": 10.0, "dt": 0.01},
    }


def test_the_monodromy_is_sized_by_its_edges():
    # relative information holds one value per edge: a complete graph of 40 is 3200 x 3200
    assert monodromy_size(40, 40 * 39, "relative") == 2 * 40 + 2 * 1560
    assert monodromy_size(40, 40 * 39, "messages") == 160
    assert round_seconds(40, 1560, "relative") > 1e3 * round_seconds(40, 1560, "messages")


@pytest.mark.parametrize(("agents", "information"), [(40, "relative"), (150, "relative")])
def test_a_tdma_round_past_its_bound_is_refused_up_front(agents, information):
    """Complete graphs on relative information: 40 agents took more than 400 s and 150
    ended in "out of memory" (16 GB per matrix); both are now answered at once."""
    data = scenario(
        agents,
        {"kind": "complete", "agents": agents},
        {"kind": "tdma", "slot": 0.05, "information": information},
    )
    cert = shoal.design(build_scenario(data))
    channel = cert.channel
    assert channel.stable is None and channel.method == "not certified"
    size = 2 * agents + 2 * agents * (agents - 1)
    note = channel.notes[0]
    assert f"{agents} agents and {agents * (agents - 1)} edges" in note
    assert f"{size} x {size}" in note and f"more than {ROUND_SECONDS:g} s" in note
    # the same fleet on messages (4N x 4N) is certified
    data["channel"]["information"] = "messages"
    if agents <= 40:
        assert shoal.design(build_scenario(data)).channel.stable is not None


def test_the_first_order_scan_refuses_what_does_not_fit_and_the_age_bound_answers():
    topology = graph.random(12, 2.0, seed=1)
    systems, method = delay_systems(
        K1, K2, topology.laplacian().toarray(), "messages", "first-order", 12
    )
    assert method == "whole-system"
    each = evaluation_seconds(systems, COLLOCATION_POINTS)
    assert each * 205 > SCAN_SECONDS  # one range of the scan does not fit
    with pytest.raises(WorkBoundError, match=r"1 system of 24 states \(1176 unknowns each\)"):
        spectrum_margin(systems, 0.3)
    data = scenario(
        12,
        {"kind": "random", "agents": 12, "mean_in_degree": 2.0, "seed": 1},
        {"kind": "delay", "delay": 0.3, "information": "messages", "hold": "first-order"},
    )
    channel = shoal.design(build_scenario(data)).channel
    assert channel.method in ("age bound", "not certified")
    assert any("roots not computed: the roots' scan needs about" in n for n in channel.notes)


def test_a_scan_that_fits_only_in_part_says_where_it_stopped():
    topology = graph.cycle(4)
    systems, _ = delay_systems(
        K1, K2, topology.laplacian().toarray(), "relative", "first-order", 12
    )
    each = evaluation_seconds(systems, COLLOCATION_POINTS)
    # room for two ranges only: [0, 1] and [1, 2]
    found = spectrum_margin(systems, 0.01, seconds=each * (2 * 160 + 45) * 1.01)
    if found.margin is None:
        assert found.bounded and found.scanned == pytest.approx(2.0)
    with pytest.raises(WorkBoundError):
        spectrum_margin(systems, 0.01, seconds=each * 100)


def test_a_gain_search_past_its_bound_is_refused_naming_the_option(tmp_path):
    topology = graph.random(8, 2.0, seed=3)
    laplacian = topology.laplacian().toarray()
    nonzero = topology.nonzero_eigenvalues()
    channel = Delay(0.3, "messages")
    with pytest.raises(ScenarioError) as err:
        search_gains(K1, K2, laplacian, nonzero, channel.links(topology), seconds=1.0)
    assert err.value.where == "--search-gains" and "root evaluations of" in err.value.what
    # and through the CLI: TDMA over a complete graph of 30 on relative information
    data = scenario(
        30,
        {"kind": "complete", "agents": 30},
        {"kind": "tdma", "slot": 0.05, "information": "relative"},
    )
    path = tmp_path / "s.toml"
    from shoal.toml_text import dumps

    path.write_text(dumps(data))
    proc = subprocess.run(
        [sys.executable, "-m", "shoal.cli", "design", str(path), "--search-gains", "--json"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: --search-gains: the search needs about")
    assert "monodromies of 1800 x 1800" in lines[0]
    assert not proc.stdout or json.loads(proc.stdout) is not None


def test_the_loss_estimate_is_counted_by_its_edges_and_refused_past_its_budget(monkeypatch):
    """A complete graph of 40 on messages: 40 agents passed the old 40-agent cap, but its
    estimate steps 3200 states (one held value per edge) through 4000 slots of 200 runs,
    about 450 s. It is refused up front, naming the size; a ring of 50 (200 states) is estimated,
    which the old cap did not allow."""
    from shoal.certify import loss_estimate
    from shoal.certify.cost import LOSS_SECONDS, loss_estimate_seconds

    assert loss_estimate_seconds(40, 1560, 40, 200, 100) > 10 * LOSS_SECONDS
    assert loss_estimate_seconds(50, 50, 50, 200, 100) < LOSS_SECONDS
    lossy = {"kind": "tdma", "slot": 0.05, "loss": "independent", "loss_probability": 0.1}
    estimated = []
    original = loss_estimate.estimate_loss

    def counted(*args, **kwargs):
        estimated.append(args[2].shape[0])
        return original(*args, **kwargs)

    monkeypatch.setattr(loss_estimate, "estimate_loss", counted)
    big = shoal.design(build_scenario(scenario(40, {"kind": "complete", "agents": 40}, lossy)))
    note = next(n for n in big.channel.notes if n.startswith("losses not estimated"))
    assert "3200 states: 40 agents, 1560 edges" in note and f"{LOSS_SECONDS:g} s" in note
    assert big.channel.stable is None and big.channel.extra["loss_estimate"] is None
    assert estimated == []  # refused before any of it ran
    ring = shoal.design(build_scenario(scenario(50, {"kind": "cycle", "agents": 50}, lossy)))
    assert estimated == [50] and ring.channel.extra["loss_estimate"]["runs"] == 200
