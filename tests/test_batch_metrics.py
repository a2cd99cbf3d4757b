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


def test_a_batch_laid_out_run_by_run_gives_the_same_bits():
    # superposition hands the pass (T, B, N, n) views of run-major memory; the pass then
    # walks run by run: every metric and E(t) equal to the bit to the time-major pass
    rng = np.random.default_rng(3)
    t = np.linspace(0.0, 10.0, 201)
    shape = (t.size, 6, 4, 2)
    fx, fv = rng.normal(size=(t.size, 1, 4, 2)), rng.normal(size=(t.size, 1, 4, 2))
    cx, cv = rng.normal(size=(t.size, 6, 2)), rng.normal(size=(t.size, 6, 2))
    arrays = [rng.normal(size=shape) for _ in range(3)]
    decay = np.exp(-t)[:, None, None, None]  # an error that settles within the run
    arrays[0] = arrays[0] * decay + fx + cx[:, :, None]
    arrays[1] = arrays[1] * decay + fv + cv[:, :, None]
    run_major = [
        np.ascontiguousarray(a.transpose(1, 0, 2, 3)).transpose(1, 0, 2, 3) for a in arrays
    ]
    assert run_major[0].strides[1] > run_major[0].strides[0]
    want = batch_metrics(t, *arrays, (fx, fv), (cx, cv))
    got = batch_metrics(t, *run_major, (fx, fv), (cx, cv))
    for name, values in want.items():
        assert np.array_equal(got[name], values), name
    assert np.isfinite(got["settling_time_1pct"]).all()
