"""One BLAS thread for shoal's small linear algebra.

The design and the engine multiply 2 x 2 and N x N matrices (N a fleet, often small), far
below the size where BLAS threads pay. OpenBLAS spins a thread per core on each call all
the same, and beside other processes doing the same those threads fight for the cores: a
run of paper-sim1 took 18.7 s instead of 4.5 s on a busy machine
(``benchmarks/bench_load.py`` measures it). :func:`one_blas_thread` holds every BLAS
library loaded in the process to one thread while shoal works (numba's own threads, which
spread the large fleets, are not BLAS and are left alone).
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

_controller: list[Any] = []


@contextmanager
def one_blas_thread() -> Iterator[None]:
    """Limit every loaded BLAS library to one thread inside the block (nests freely)."""
    if not _controller:
        from threadpoolctl import ThreadpoolController  # numpy and scipy are loaded by now

        _controller.append(ThreadpoolController())
    with _controller[0].limit(limits=1, user_api="blas"):
        yield
