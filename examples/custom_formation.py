"""A formation of your own, as a Python function: a line abreast that turns with its course.

Four vehicles on a star (every agent hears agent 1) run a lawn-mower leg: the line sweeps
north, and its spacing opens from 8 m to 16 m. The function returns m_x, m_v and m_v' per agent
and axis; shoal checks Theorem 1's feasibility on it by sampling (the velocity offset must be
the derivative of the position offset, up to a part shared by all agents).
Run: python examples/custom_formation.py
"""

import numpy as np

import shoal


def line_abreast(t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Offsets m_x, m_v, m_v' (time, agent, axis) of a line whose spacing opens over 100 s."""
    t = np.asarray(t, dtype=float)
    lane = np.arange(4) - 1.5  # agents 1..4 across the line
    spacing = 8.0 + 0.08 * np.clip(t, 0.0, 100.0)
    rate = np.where((t > 0.0) & (t < 100.0), 0.08, 0.0)
    zeros = np.zeros((*t.shape, 4))
    east = spacing[..., None] * lane
    position = np.stack([zeros, east], axis=-1)
    velocity = np.stack([zeros, rate[..., None] * lane], axis=-1)
    acceleration = np.zeros_like(position)  # the opening rate jumps at 0 and 100 s only
    return position, velocity, acceleration


formation = shoal.CallableFormation(
    line_abreast, n_agents=4, dimension=2, breakpoint_times=(100.0,)
)
star = shoal.graph.star(4)
scenario = shoal.make_scenario(
    "line-abreast",
    star,
    formation,
    initial_position=[[0.0, -12.0], [1.0, -4.0], [-1.0, 4.0], [0.0, 12.0]],
    initial_velocity=np.zeros((4, 2)),
    duration=150.0,
)
cert = shoal.design(scenario)
print(
    f"feasible: {cert.feasibility.feasible} ({cert.feasibility.method}); stable: {cert.stability.stable}"
)
ds = shoal.simulate(scenario, certificate=cert)
print(f"final formation error {float(ds.formation_error[-1]):.3g}")
