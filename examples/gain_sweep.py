"""A sweep from Python: how the centre's decay rate changes the formation's settling time.

Runs paper-sim3's rotating pentagon with the centre's two modes at five decay rates, as one
batch through the engine, and prints each run's settling time (E below 1 % of E(0)).
Run: python examples/gain_sweep.py
"""

import numpy as np

import shoal
from shoal.output.metrics import settling_time
from shoal.sim import Fleet, run

base = shoal.load_scenario("paper-sim3")
rates = [0.1, 0.2, 0.4, 0.8, 1.6]
K1 = np.array([shoal.k1_from_modes([-r, -r]) for r in rates])  # one row per run
# Theorem 2 designs K2 from K1 and the graph: one design per run
K2 = np.array([shoal.theorem2_gain(k, base.topology.lambda2().real).K2 for k in K1])
runs = len(rates)
position = np.broadcast_to(base.initial_position, (runs, *base.initial_position.shape))
velocity = np.broadcast_to(base.initial_velocity, (runs, *base.initial_velocity.shape))
result = run(
    Fleet(base.topology, K1, K2, position, velocity),
    base.formation,
    duration=60.0,
    dt=0.01,
    output_dt=0.1,
)
m = base.formation.evaluate(result.times)
for b, r in enumerate(rates):
    offset = result.position[:, b] - m.position
    error = np.linalg.norm(offset - offset.mean(axis=1, keepdims=True), axis=-1).max(axis=1)
    settle = settling_time(result.times, error, 0.01 * error[0])
    print(f"centre modes at -{r:g} 1/s: shape within 1 % from t = {settle} s")
