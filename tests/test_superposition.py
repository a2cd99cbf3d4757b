"""Sweeps of initial states over linear fleets: superposed from the basis, equal to the engine.

Every run of a batch is compared with the engine's own batched integration of the same runs
(positions, velocities and commands at every output time), on the three paper simulations
and over a delay and a TDMA channel; the route is refused for what is not linear.
"""

import tomllib

import numpy as np
import pytest

from shoal.formation.batch import as_formation
from shoal.mission.design import design
from shoal.scenario.load import build_scenario, packaged_text
from shoal.sim import Fleet, run
from shoal.sweep.model import apply_values
from shoal.sweep.runner import run_chunk
from shoal.sweep.superpose import superposed, why_not_superposed

DELAY = '\n[channel]\nkind = "delay"\ndelay = 0.3\n'
TDMA = '\n[channel]\nkind = "tdma"\nslot = 0.2\n'


def text_of(name, extra="", duration=None):
    text = packaged_text(name)
    if duration is not None:
        text = text.replace("duration = 60.0", f"duration = {duration}")
    return text + extra


def group_of(text, n_runs, seed=0):
    base = tomllib.loads(text)
    base.setdefault("initial", {})
    rng = np.random.default_rng(seed)
    cache, group, cert = {}, [], None
    for k in range(n_runs):
        values = {
            "initial.random.seed": int(rng.integers(1e6)),
            "initial.random.scale": float(rng.uniform(1, 5)),
        }
        sc = build_scenario(apply_values(base, values), cache=cache)
        cert = cert or design(sc, capability=False, resilience=False)
        group.append((k, sc, cert))
    return group


def engine(group):
    first, cert = group[0][1], group[0][2]
    s = first.simulation
    fleet = Fleet(
        first.topology,
        cert.K1,
        cert.K2,
        np.stack([sc.initial_position for _, sc, _ in group]),
        np.stack([sc.initial_velocity for _, sc, _ in group]),
    )
    return run(
        fleet,
        as_formation(first.formation),
        duration=s.duration,
        dt=s.dt,
        output_dt=s.output_dt,
        channel=first.channel,
        controller_period=first.controller_period,
    )


@pytest.mark.parametrize(
    ("name", "extra"),
    [
        ("paper-sim1", ""),
        ("paper-sim2", ""),
        ("paper-sim3", ""),
        ("paper-sim1", DELAY),
        ("paper-sim2", TDMA),
        ("paper-sim1", "\n[controller]\nperiod = 0.1\n"),
    ],
    ids=["sim1", "sim2", "sim3", "sim1-delay", "sim2-tdma", "sim1-sampled"],
)
def test_superposed_runs_equal_the_engines_batch(name, extra):
    duration = 30.0 if extra else None  # the channels' numpy paths: half the run
    group = group_of(text_of(name, extra, duration), 25)  # the basis is 21 runs
    assert why_not_superposed(group) is None
    got, want = superposed(group), engine(group)
    assert np.array_equal(got.times, want.times)
    for part in ("position", "velocity", "control"):
        a, b = getattr(got, part), getattr(want, part)
        assert a.shape == b.shape
        # per run, relative to the run's own largest value: rounding in the sums only
        scale = np.max(np.abs(b), axis=(0, 2, 3))
        assert np.max(np.max(np.abs(a - b), axis=(0, 2, 3)) / scale) < 1e-9, part


@pytest.mark.parametrize(
    ("extra", "reason"),
    [
        ('\n[vehicle]\nmodel = "auv3dof"\nparameters = "remus100"\n', "hulls"),
        (
            '\n[channel]\nkind = "tdma"\nslot = 0.2\nloss = "independent"\n'
            "loss_probability = 0.1\n",
            "not linear",
        ),
        (
            '\n[channel]\nkind = "tdma"\nslot = 0.2\nquantize = true\npacket_bytes = 16\n'
            "position_span = 256.0\nvelocity_span = 16.0\n",
            "not linear",
        ),
        ('\n[channel]\nkind = "tdma"\nslot = 0.2\nmax_range = 30.0\n', "not linear"),
        ('\n[simulation]\nintegrator = "adaptive"\n', "adaptive"),
        ("\n[[events]]\ntime = 5.0\nlose = 3\n", "events"),
    ],
)
def test_what_is_not_linear_takes_the_engine(extra, reason):
    text = text_of("paper-sim1", duration=10.0)
    if "[simulation]" in extra:  # a key of the table the file has
        text = text.replace("[simulation]\n", '[simulation]\nintegrator = "adaptive"\n')
        extra = ""
    group = group_of(text + extra, 22)
    assert reason in why_not_superposed(group)
    assert "fewer runs" in why_not_superposed(group[:21])


def test_a_chunk_says_its_route_and_its_rows_are_the_engines():
    base = tomllib.loads(text_of("paper-sim1", duration=20.0))
    runs = [
        (k, {"initial.random.seed": 7 * k, "initial.random.scale": 1.0 + k / 10}) for k in range(24)
    ]
    rows = run_chunk(base, runs)
    assert {row["route"] for row in rows} == {"superposition"}
    alone = [run_chunk(base, [one])[0] for one in runs[::6]]  # a run alone: the engine
    assert {row["route"] for row in alone} == {"engine"}
    for row, single in zip(rows[::6], alone, strict=True):
        for name in ("final_error", "min_distance", "peak_control", "control_energy"):
            assert row[name] == pytest.approx(single[name], rel=1e-9, abs=1e-12), name
        assert row["settling_time_1pct"] == single["settling_time_1pct"]
