import numpy as np
import pytest

import shoal


@pytest.fixture(scope="session")
def sim1():
    return shoal.load_scenario("paper-sim1")


@pytest.fixture
def rng():
    return np.random.default_rng(20241213)


def engine_args(name, duration, formation=None):
    """(scenario, certificate, shoal.sim.run's fleet, formation and duration as keywords)."""
    sc = shoal.load_scenario(name)
    cert = shoal.design(sc)
    form = sc.formation if formation is None else formation
    args = {"fleet": sc.fleet(cert.K1, cert.K2), "formation": form, "duration": duration}
    return sc, cert, args


def count_parallel_calls(monkeypatch):
    """Count the calls of the compiled loop's multi-core variant (a list that grows).

    Every block of a fleet allowed the parallel loop runs it: the loop choice
    (:mod:`shoal.sim.loop_choice`) would otherwise take the serial loop on a busy machine,
    or where it times faster, and the test would not exercise the multi-core kernel.
    """
    from shoal.sim import loop_choice, rk4

    class AlwaysParallel(loop_choice.LoopChoice):
        def next_block(self):
            return self.parallel_allowed, None, False

    monkeypatch.setattr(rk4, "LoopChoice", AlwaysParallel)

    calls = []
    generate = rk4.compiled_loop

    def counting(*kinds):
        serial, parallel = generate(*kinds)

        def counted(*args):
            calls.append(1)
            return parallel(*args)

        return serial, counted

    monkeypatch.setattr(rk4, "compiled_loop", counting)
    return calls


def swap(args, **fields):
    """``engine_args``'s run arguments with some of the fleet's fields replaced (vehicle=...)."""
    from dataclasses import replace

    return {**args, "fleet": replace(args["fleet"], **fields)}
