"""The executor seam: in-process, local processes, Ray; same results in the same order."""

import os
import sys

import pytest

from ciqr_host.errors import CiqrError
from ciqr_host.studies.executor import (CHUNKS_PER_WORKER, InProcessExecutor, ProcessExecutor, RayExecutor, chunks,
                                        default_chunksize, make_executor, on_this_machine, placement_note)


def square_with_pid(x):
    """Module-level, so spawned workers can import it."""
    return x * x, os.getpid()


def fail_on_three(x):
    if x == 3:
        raise ValueError("three is not allowed")
    return x


def test_executor_in_process_maps_in_order_in_this_process():
    results = InProcessExecutor().map(square_with_pid, range(5))
    assert [r for r, _ in results] == [0, 1, 4, 9, 16]
    assert {pid for _, pid in results} == {os.getpid()}


@pytest.mark.parametrize("chunksize", [None, 1, 3])
def test_executor_processes_return_ordered_results_from_other_processes(chunksize):
    with ProcessExecutor(2, chunksize) as executor:
        results = executor.map(square_with_pid, range(11))
        again = executor.map(square_with_pid, [5, 4])  # the pool is reused
    assert [r for r, _ in results] == [x * x for x in range(11)]
    assert [r for r, _ in again] == [25, 16]
    assert os.getpid() not in {pid for _, pid in results}


def test_executor_processes_propagate_the_workers_exception():
    with ProcessExecutor(2) as executor, pytest.raises(ValueError, match="three"):
        executor.map(fail_on_three, range(6))


def test_executor_empty_map_starts_no_pool():
    executor = ProcessExecutor(2)
    assert executor.map(square_with_pid, []) == []
    assert executor._pool is None


def test_make_executor_picks_the_backend_from_the_options():
    assert isinstance(make_executor(1), InProcessExecutor)
    with make_executor(3) as executor:
        assert isinstance(executor, ProcessExecutor) and executor.workers == 3
    with pytest.raises(CiqrError, match="--workers must be at least 1"):
        make_executor(0)


def test_ray_executor_without_ray_installed_is_one_clear_error(monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray -> ImportError
    with pytest.raises(CiqrError) as info:
        make_executor(1, ray_address="auto")
    message = str(info.value.message)
    assert "Ray" in message and "pip install" in message and "\n" not in message
    with pytest.raises(CiqrError, match="address"):
        RayExecutor("")


def test_ray_executor_on_a_local_cluster_gives_the_in_process_results():
    pytest.importorskip("ray")
    from ciqr_host.studies.objectives import noisy_sphere
    from ciqr_host.studies.pso import EvaluationTask

    # Ray workers import functions by module: an installed module's, not a test file's.
    tasks = [EvaluationTask((0.1 * i, -0.2 * i), seed=100 + i, iteration=0, particle=i) for i in range(9)]
    with RayExecutor("local", chunksize=2) as executor:
        results = executor.map(noisy_sphere, tasks)
        again = executor.map(noisy_sphere, tasks[:3])  # the same actors
        import ray
        addresses = {node["NodeManagerAddress"] for node in ray.nodes()}
    assert results == [noisy_sphere(task) for task in tasks] and again == results[:3]
    assert sum(executor.items_per_node.values()) == 12 and len(executor.items_per_node) == 1
    assert placement_note(executor).startswith("ray: 12 items on 1 node(s): ")
    assert addresses == {"127.0.0.1"}  # a private cluster stays on loopback


def test_ray_executor_knows_a_cluster_on_this_machine():
    assert on_this_machine("local") and on_this_machine("127.0.0.1:6379") and on_this_machine("localhost:1")
    assert on_this_machine("ray://127.0.0.1:10001")
    assert not on_this_machine("10.0.0.5:6379") and not on_this_machine("auto") and not on_this_machine("head:6379")
    assert placement_note(InProcessExecutor()) is None


def _loads_of_equal_items(n_items: int, workers: int) -> list[int]:
    """Items each worker runs when equal-cost chunks go to whichever worker is free first (Pool.map)."""
    loads = [0] * workers
    for chunk in chunks(list(range(n_items)), default_chunksize(n_items, workers)):
        loads[loads.index(min(loads))] += len(chunk)
    return loads


def test_executor_chunks_keep_the_workers_equally_busy():
    # A PSO iteration of the paper's swarm (10 particles) on 2 workers: 5 each,
    # not 6 and 4 (chunks of 2 made one worker wait a sixth of every iteration).
    assert _loads_of_equal_items(10, 2) == [5, 5]
    for workers in range(1, 9):
        for n_items in range(1, 200):
            size = default_chunksize(n_items, workers)
            # A chunk is at most a CHUNKS_PER_WORKER-th of a worker's share (or one item) ...
            assert size == 1 or size <= n_items / (CHUNKS_PER_WORKER * workers)
            # ... so the last worker to finish is at most one chunk behind the first.
            loads = _loads_of_equal_items(n_items, workers)
            assert sum(loads) == n_items and max(loads) - min(loads) <= size


def test_executor_chunking_covers_every_item_once():
    assert default_chunksize(10, 2) == 1  # floor(10 / 8), at least 1
    assert default_chunksize(3, 4) == 1
    assert default_chunksize(100, 2) == 12
    assert chunks(list(range(7)), 3) == [[0, 1, 2], [3, 4, 5], [6]]
