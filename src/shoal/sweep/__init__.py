"""Parameter sweeps and Monte Carlo: SWEEP.toml, batched chunks, Dask, resume (issue 5).

- :mod:`shoal.sweep.spec` reads and checks a sweep file into every run's values;
- :mod:`shoal.sweep.runner` simulates one chunk of runs in batches (a Dask task);
- :mod:`shoal.sweep.kept_runs` gives a batch's predicted centre and writes the runs kept;
- :mod:`shoal.sweep.store` persists finished chunks and writes runs.csv and sweep.json;
- :mod:`shoal.sweep.execute` runs the chunks on an embedded or a remote Dask cluster;
- :mod:`shoal.sweep.plots` draws each metric's distribution and each metric against each key.

It may import every layer up to :mod:`shoal.output` (it builds scenarios, designs and runs
them, and writes their metrics); only the CLI imports it.
"""
