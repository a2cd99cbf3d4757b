"""How a sweep cuts its runs into chunks: the layout, the sizing from a measured run, and
a sized sweep on a real two-worker cluster that resumes with the same chunks."""

import json

import numpy as np
import pytest

from shoal.sweep.chunks import (
    MAX_TASKS,
    ChunkLayout,
    default_chunk_size,
    memory_cap,
    sized_chunk,
)
from shoal.sweep.execute import execute
from shoal.sweep.report import finish
from shoal.sweep.spec import parse_sweep
from shoal.sweep.store import open_folder


def test_every_layout_covers_every_run_once_in_order():
    rng = np.random.default_rng(3)
    for _ in range(500):
        n = int(rng.integers(1, 400))
        layout = ChunkLayout(int(rng.integers(1, 50)), int(rng.integers(0, 5)), None)
        first = layout.chunks(n)
        assert len(first) <= layout.first_count
        whole = ChunkLayout(layout.first_size, layout.first_count, int(rng.integers(1, 90)))
        runs = [r for chunk in whole.chunks(n) for r in chunk]
        assert runs == list(range(n))
        assert whole.chunks(n)[: len(first)] == first  # sizing keeps the first chunks
        assert ChunkLayout.from_json(whole.as_json()) == whole


@pytest.mark.parametrize("per_run", [1e-4, 1e-3, 4e-3, 0.05, 2.0])
@pytest.mark.parametrize("remaining", [100, 10_000, 10**6, 10**8])
def test_sized_chunks_keep_their_bounds(per_run, remaining):
    run_bytes = 550_000  # paper-sim1: 1201 outputs of 5 agents
    size = sized_chunk(per_run, remaining, 2, 16, run_bytes)
    cap = memory_cap(run_bytes)
    assert 16 <= size <= cap
    # a few seconds of work, unless the first size or the task count asks more
    assert size <= max(16, int(2.0 / per_run), -(-remaining // MAX_TASKS))
    if remaining / MAX_TASKS <= cap:
        assert -(-remaining // size) <= MAX_TASKS
    else:  # memory wins over the task count
        assert size == cap


def test_the_default_chunk_respects_the_memory_cap():
    assert default_chunk_size(10**4, 2) == 256
    assert default_chunk_size(64, 2) == 8
    big = 400_000_000  # one run's output: 0.4 GB
    assert default_chunk_size(10**4, 2, big) == memory_cap(big) == 1


def test_a_sized_sweep_measures_its_first_chunks_and_resumes_with_the_same_chunks(tmp_path):
    # 400 runs on a real two-process cluster: two first chunks of 50 runs, the rest sized
    # from the first to finish; one later chunk removed, the sweep run again computes it
    # alone, cut the same way
    from dask.distributed import LocalCluster

    sweep = parse_sweep(
        'base = "paper-sim1"\n[vary]\n"initial.random.seed" = { range = [0, 400] }\n'
    )
    with LocalCluster(n_workers=2, threads_per_worker=1, dashboard_address=None) as cluster:
        folder = open_folder(tmp_path / "out", sweep.fingerprint, restart=False, force=False)
        outcome = execute(sweep, folder, scheduler=cluster.scheduler_address, workers=2)
        finish(sweep, folder, outcome, cluster.scheduler_address)
        folder.release()
        info = json.loads((tmp_path / "out" / "sweep.json").read_text())
        assert info["first_chunks"] == 2 and info["first_chunk_size"] == 50
        size = info["chunk_size"]
        assert size >= 50
        assert info["chunks"] == 2 + -(-300 // size)
        assert [row["run"] for row in outcome.rows] == list(range(400))
        assert outcome.counts == {"ok": 400}
        last = sorted((tmp_path / "out" / "chunks").iterdir())[-1]
        last.unlink()
        folder = open_folder(tmp_path / "out", sweep.fingerprint, restart=False, force=False)
        again = execute(sweep, folder, scheduler=cluster.scheduler_address, workers=2)
        folder.release()
    assert again.computed_chunks == 1 and again.skipped_chunks == info["chunks"] - 1
    assert [row["run"] for row in again.rows] == list(range(400))
    for before, after in zip(outcome.rows, again.rows, strict=True):
        assert before["final_error"] == after["final_error"]


def test_runs_csv_is_written_in_run_order_as_the_chunks_arrive(tmp_path):
    import csv

    from shoal.sweep.store import PARTIAL_CSV, RowStream

    folder = open_folder(tmp_path / "out", "f" * 16, restart=False, force=False)
    values = [{"initial.random.seed": r} for r in range(6)]
    stream = RowStream(folder, ["run", "initial.random.seed", "status"])
    done = {}
    for k in (2, 0, 1):  # chunks of two runs, out of order
        done[k] = [{"run": r, "status": "ok"} for r in (2 * k, 2 * k + 1)]
        stream.add(done, values)
        lines = (tmp_path / "out" / PARTIAL_CSV).read_text().splitlines()
        assert len(lines) - 1 == stream.rows == (0 if k == 2 else 2 if k == 0 else 6)
    assert not (tmp_path / "out" / "runs.csv").exists()  # nothing half-written in its place
    stream.commit()
    rows = list(csv.DictReader((tmp_path / "out" / "runs.csv").open()))
    assert [int(r["run"]) for r in rows] == list(range(6))
    assert [int(r["initial.random.seed"]) for r in rows] == list(range(6))
    assert not (tmp_path / "out" / PARTIAL_CSV).exists()
    again = RowStream(folder, ["run"])
    again.discard()
    assert not (tmp_path / "out" / PARTIAL_CSV).exists()
    folder.release()
