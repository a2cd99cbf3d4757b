"""Parameter sweeps and Monte Carlo: SWEEP.toml, batched chunks, Dask, resume (issue 5).

- :mod:`shoal.sweep.spec` reads and checks a sweep file into every run's values;
- :mod:`shoal.sweep.runner` simulates one chunk of runs in batches (a Dask task);
- :mod:`shoal.sweep.store` persists finished chunks and writes runs.csv and sweep.json;
- :mod:`shoal.sweep.execute` runs the chunks on an embedded or a remote Dask cluster.
"""
