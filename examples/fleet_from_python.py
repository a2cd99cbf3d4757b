"""A fleet built in Python, without a scenario file: certify it, simulate it, read the numbers.

Six vehicles on a directed ring (agent i hears agent i-1) hold a hexagon of radius 12 m that
rotates once every two minutes. Run: python examples/fleet_from_python.py [OUTPUT_DIR]
"""

import sys
from pathlib import Path

import numpy as np

import shoal
from shoal.formation.shapes import rotating_polygon

out = Path(sys.argv[1] if len(sys.argv) > 1 else "example-output") / "fleet_from_python"

ring = shoal.graph.cycle(6)  # receiver rows: W[i, j] > 0 means agent i hears agent j
hexagon = rotating_polygon(6, radius=12.0, omega=2 * np.pi / 120.0)
rng = np.random.default_rng(7)
scenario = shoal.make_scenario(
    "hexagon-ring",
    ring,
    hexagon,
    initial_position=rng.uniform(-20.0, 20.0, (6, 2)),
    initial_velocity=np.zeros((6, 2)),
    K1=shoal.k1_from_modes([-0.3, -0.3]),  # the centre settles, critically damped
    duration=120.0,
)

cert = shoal.design(scenario)
print(f"achievable: {cert.ok}; K2 by Theorem 2: {np.round(cert.K2, 4).tolist()}")
ds = shoal.simulate(scenario, certificate=cert)
print(
    f"final formation error {float(ds.formation_error[-1]):.3g} (from {float(ds.formation_error[0]):.3g})"
)
figures = shoal.save_figures(ds, out)
print(f"{len(figures)} figures in {out}")
