"""The compiled AUV model against an independent numpy oracle, and its fused RK4 path."""

from dataclasses import replace

import numba
import numpy as np
import pytest

from auv_reference import rates as reference_rates
from conftest import count_parallel_calls, engine_args, swap
from shoal.errors import ShoalError
from shoal.sim import Fleet, run
from shoal.vehicles import auv3dof
from shoal.vehicles.auv3dof import AUV3DOF, Current, GaussMarkov
from shoal.vehicles.hulls import hull

OPTIONS = {
    "nominal": {},
    "limits": {"limits": (20.0, 15.0, 3.0)},
    "fixed heading, uncertain plant": {"heading": 0.3},
    "current with feed-forward": {"current": Current(0.3, 0.7), "feedforward": True},
    "Gauss-Markov current": {"current": Current(0.3, 0.7, GaussMarkov(0.1, 0.05, 3))},
}


class _GenericAUV(AUV3DOF):
    """The same vehicle through the generic (numpy-stepped) RK4 path."""


@pytest.mark.parametrize("option", list(OPTIONS))
@pytest.mark.parametrize("name", ["remus100", "cybership2", "diag185"])
def test_kernel_equals_the_matrix_form_of_the_model(name, option, rng):
    h = hull(name)
    kw = OPTIONS[option]
    plant = h.scaled(1.1, 0.9, 1.2) if "heading" in kw else h
    vehicle = AUV3DOF(plant, h, **kw)
    eta = rng.normal(size=(3, 8, 3)) * [5.0, 5.0, 4.0]  # headings beyond +-pi: ssa wraps
    nu = rng.normal(size=(3, 8, 3))
    nu[0, :3] *= 0.01  # slower than COURSE_MIN_SPEED: the course holds the heading
    command = rng.normal(size=(3, 8, 2))
    got = vehicle.rates(2.3, (eta, nu), command)
    vc, ac = vehicle.current_at(2.3, eta.shape[:-1])
    want = reference_rates(vehicle, vc, ac, eta, nu, command)
    for g, w in zip(got, want, strict=True):
        # two orders of the same sums: a few ulps of the largest term
        assert np.abs(g - w).max() <= 1e-13 * (1.0 + np.abs(w).max())
    if "limits" in kw:
        assert np.any(np.abs(got[3]) > np.asarray(kw["limits"]))  # the clip was exercised


@pytest.mark.parametrize("option", ["nominal", "limits", "Gauss-Markov current"])
def test_fused_auv_path_equals_the_generic_rk4(option):
    _, _, args = engine_args("paper-sim2", 20.0)
    h = hull("remus100")
    kw = dict(OPTIONS[option])
    if "current" in kw:
        kw["current"] = Current(0.3, 0.7, GaussMarkov(0.1, 0.05, 3), horizon=25.0)
    fast = run(**swap(args, vehicle=AUV3DOF(h, h, **kw)), dt=0.01, output_dt=0.05)
    generic = run(**swap(args, vehicle=_GenericAUV(h, h, **kw)), dt=0.01, output_dt=0.05)
    assert not fast.partial and not generic.partial
    # the same arithmetic; cos and sin of numpy and of libm may differ in the last ulp
    for a, b in zip(fast.states, generic.states, strict=True):
        assert np.abs(a - b).max() <= 1e-12 * (1.0 + np.abs(b).max())
    assert np.abs(fast.extra["force"][1] - generic.extra["force"][1]).max() <= 1e-10


def test_batched_auv_runs_equal_separate_runs(rng):
    sc, cert, _ = engine_args("paper-sim1", 15.0)
    h = hull("cybership2")
    vehicle = AUV3DOF(h, h, current=Current(0.2, 1.0))
    x0 = sc.initial_position + rng.normal(size=(3, 5, 2))
    v0 = sc.initial_velocity + 0.3 * rng.normal(size=(3, 5, 2))
    k1 = np.stack([cert.K1] * 3)
    k2 = cert.K2 * np.array([[1.0], [1.3], [0.8]])
    batch = run(
        Fleet(sc.topology, k1, k2, x0, v0, vehicle=vehicle),
        sc.formation,
        duration=15.0,
        dt=0.01,
        output_dt=0.05,
    )
    for b in range(3):
        one = run(
            Fleet(sc.topology, k1[b], k2[b], x0[b], v0[b], vehicle=vehicle),
            sc.formation,
            duration=15.0,
            dt=0.01,
            output_dt=0.05,
        )
        assert np.abs(batch.position[:, b] - one.position).max() <= 1e-12
        assert np.abs(batch.states[1][:, b] - one.states[1]).max() <= 1e-12


def test_a_batch_of_vehicles_each_with_its_own_hull_limits_and_current_equals_separate_runs(rng):
    sc, _, args = engine_args("paper-sim1", 15.0)
    h = hull("remus100")
    vehicles = [
        AUV3DOF(h, h, limits=h.limits, current=Current(0.2, 0.5, GaussMarkov(0.1, 0.05, 1))),
        AUV3DOF(h.scaled(1.1, 1.0, 0.9), h, limits=(30.0, 30.0, 8.0), current=Current(0.3, 1.0)),
        AUV3DOF(h, h, limits=h.limits, heading=0.2, current=Current(0.3, 1.0), feedforward=True),
    ]
    x0 = sc.initial_position + rng.normal(size=(3, 5, 2))
    v0 = np.broadcast_to(sc.initial_velocity, x0.shape)
    fleet = args["fleet"]
    steps = {"duration": 15.0, "dt": 0.01, "output_dt": 0.05}
    fused = run(
        replace(fleet, initial_position=x0, initial_velocity=v0, vehicle=vehicles),
        sc.formation,
        **steps,
    )
    generic_vehicles = [_GenericAUV(**{k: getattr(v, k) for k in _FIELDS}) for v in vehicles]
    generic = run(
        replace(fleet, initial_position=x0, initial_velocity=v0, vehicle=generic_vehicles),
        sc.formation,
        **steps,
    )
    for b, vehicle in enumerate(vehicles):
        one = run(
            replace(fleet, initial_position=x0[b], initial_velocity=v0[b], vehicle=vehicle),
            sc.formation,
            **steps,
        )
        assert np.abs(fused.position[:, b] - one.position).max() <= 1e-12
        assert np.abs(fused.extra["force"][1][:, b] - one.extra["force"][1]).max() <= 1e-10
    for a, b in zip(fused.states, generic.states, strict=True):
        assert np.abs(a - b).max() <= 1e-12 * (1.0 + np.abs(b).max())
    # the runs really differ: each member's own current and hull act on its run
    assert np.abs(fused.position[:, 0] - fused.position[:, 2]).max() > 0.1


def test_a_batch_needs_one_vehicle_per_run():
    sc, _, args = engine_args("paper-sim1", 1.0)
    h = hull("remus100")
    x0 = np.stack([sc.initial_position] * 3)
    with pytest.raises(ShoalError, match="2 vehicle models for a batch of 3 runs"):
        run(
            Fleet(
                args["fleet"].topology,
                args["fleet"].K1,
                args["fleet"].K2,
                x0,
                x0,
                vehicle=[AUV3DOF(h, h), AUV3DOF(h, h)],
            ),
            args["formation"],
            duration=1.0,
            dt=0.01,
            output_dt=0.05,
        )


def test_the_multi_core_auv_kernel_equals_the_one_core_kernel(monkeypatch, rng):
    sc, _, args = engine_args("paper-sim1", 5.0)
    h = hull("remus100")
    vehicles = [AUV3DOF(h, h, limits=h.limits, current=Current(0.1 * b, 1.0)) for b in range(2)]
    x0 = sc.initial_position + rng.normal(size=(2, 5, 2))
    v0 = np.broadcast_to(sc.initial_velocity, x0.shape)
    one_core = run(
        Fleet(args["fleet"].topology, args["fleet"].K1, args["fleet"].K2, x0, v0, vehicle=vehicles),
        args["formation"],
        duration=5.0,
        dt=0.01,
        output_dt=0.05,
    )
    calls = count_parallel_calls(monkeypatch)
    monkeypatch.setattr(auv3dof, "PARALLEL_MIN_VALUES", 1)
    multi_core = run(
        Fleet(args["fleet"].topology, args["fleet"].K1, args["fleet"].K2, x0, v0, vehicle=vehicles),
        args["formation"],
        duration=5.0,
        dt=0.01,
        output_dt=0.05,
    )
    if numba.get_num_threads() > 1:
        assert calls
    # each vehicle's arithmetic is the same on any thread: bit for bit
    for a, b in zip(one_core.states, multi_core.states, strict=True):
        assert np.array_equal(a, b)


_FIELDS = ("plant", "controller", "heading", "limits", "current", "feedforward")
