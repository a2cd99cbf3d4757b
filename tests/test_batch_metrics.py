"""The compiled pass over a sweep batch against the numpy metrics it replaces."""

import numpy as np
import pytest

from shoal.output.batch_metrics import batch_metrics
from shoal.output.metrics import run_metrics
from shoal.sim.result import formation_error


@pytest.mark.parametrize("shared_formation", [True, False])
@pytest.mark.parametrize("agents", [1, 5, 17])
def test_the_compiled_pass_equals_the_numpy_metrics(shared_formation, agents):
    # random batches with a decaying error (so both settling times are crossed): every
    # metric to 1e-12 relative; the settling times exactly (the same sample is the first)
    rng = np.random.default_rng(agents)
    t = np.linspace(0.0, 20.0, 401)
    runs = 7
    decay = np.exp(-rng.uniform(0.2, 1.5, runs))[None, :, None, None] ** t[:, None, None, None]
    fx = rng.normal(size=(t.size, 1 if shared_formation else runs, agents, 2))
    fv = rng.normal(size=fx.shape)
    cx, cv = rng.normal(size=(t.size, runs, 2)), rng.normal(size=(t.size, runs, 2))
    position = fx + cx[:, :, None] + decay * rng.normal(size=(1, runs, agents, 2))
    velocity = fv + cv[:, :, None] + decay * rng.normal(size=(1, runs, agents, 2))
    control = rng.normal(size=(t.size, runs, agents, 2))
    position = np.broadcast_to(position, (t.size, runs, agents, 2))
    got = batch_metrics(t, position, velocity, control, (fx, fv), (cx, cv))
    error = formation_error(position - fx - cx[:, :, None], velocity - fv - cv[:, :, None])
    want = run_metrics(t, error, position, control)
    np.testing.assert_allclose(got["error"], error, rtol=1e-12)
    for name, values in want.items():
        np.testing.assert_allclose(got[name], values, rtol=1e-12, err_msg=name)
    assert np.isfinite(want["settling_time_1e-3"]).sum() >= 3
