"""Independent tasks with this process as one of the workers (parallel.task_pool,
parallel.side_by_side): which calls run where, the order of the results, errors."""

from __future__ import annotations

import os

import pytest

from rlspaace.errors import Interrupted
from rlspaace.workflows import parallel


def _pid_of(k: int) -> tuple[int, int]:
    return k, os.getpid()


def _fails(k: int) -> int:
    raise ValueError(f"call {k} fails")


def _stopped(k: int) -> int:
    raise Interrupted(f"stopped at call {k}")


@pytest.fixture(scope="module")
def pool():
    pytest.importorskip("distributed")
    with parallel.task_pool(workers=2) as got:
        yield got


def test_a_local_pool_of_2_is_this_process_and_one_worker(pool):
    client, share = pool
    assert share == 2 and len(client.scheduler_info()["workers"]) == 1


def test_every_share_th_call_runs_here_and_the_others_on_the_cluster_in_call_order(pool):
    client, share = pool
    seen = []
    futures = parallel.side_by_side(
        client, [(_pid_of, (k,), {}) for k in range(5)], share, between=lambda f: seen.append(sorted(f))
    )
    got = [f.result() for f in futures]
    assert [k for k, _ in got] == list(range(5))
    here = [k for k, pid in got if pid == os.getpid()]
    assert here == [0, 2, 4]
    assert len({pid for k, pid in got if k not in here}) == 1  # the one worker
    # called after each local call, with the remote futures submitted before any of them
    assert seen == [[0, 1, 3], [0, 1, 2, 3], [0, 1, 2, 3, 4]]


def test_a_failing_local_call_raises_at_its_result_and_the_others_still_run(pool):
    client, share = pool
    futures = parallel.side_by_side(client, [(_fails, (0,), {}), (_pid_of, (1,), {})], share)
    with pytest.raises(ValueError, match="call 0 fails"):
        futures[0].result()
    assert futures[1].result()[0] == 1


def test_share_0_sends_every_call_to_the_cluster(pool):
    client, _ = pool
    got = [f.result() for f in parallel.side_by_side(client, [(_pid_of, (k,), {}) for k in range(3)], 0)]
    assert all(pid != os.getpid() for _, pid in got)


def test_a_stop_in_a_local_call_leaves_at_once(pool):
    """Ctrl-C in this process's share (the trainer's Interrupted) is not kept for later: the
    next local call never starts."""
    client, share = pool
    ran = []
    calls = [(_stopped, (0,), {}), (_pid_of, (1,), {}), (ran.append, (2,), {})]
    with pytest.raises(Interrupted, match="call 0"):
        parallel.side_by_side(client, calls, share)
    assert ran == []


def _started_at(k: int) -> tuple[int, int, float]:
    import time

    return k, os.getpid(), time.monotonic()


def test_with_a_cluster_still_starting_this_process_begins_its_calls_at_once():
    """task_pool(soon=True): this process's calls begin while the cluster starts (they
    waited ~1 s for it); the others go to the cluster once it is up; results in call order."""
    import multiprocessing
    import time

    pytest.importorskip("distributed")
    if "forkserver" not in multiprocessing.get_all_start_methods():
        pytest.skip("a cluster starts in the background only with a fork server")
    t0 = time.monotonic()
    with parallel.task_pool(workers=2, soon=True) as (starting, share):
        assert isinstance(starting, parallel.Starting)
        futures = parallel.side_by_side(starting, [(_started_at, (k,), {}) for k in range(4)], share)
        got = [f.result() for f in futures]
        up = starting.up_s
    assert [k for k, _, _ in got] == list(range(4))
    assert [k for k, pid, _ in got if pid == os.getpid()] == [0, 2]
    assert got[0][2] < up < got[1][2]  # call 0 began here before the cluster was up
    assert up - t0 > 0.05


def test_a_cluster_that_fails_to_start_is_a_cluster_error(monkeypatch):
    """The start's error comes back as a ClusterError naming what failed: at once if the
    start has failed already, else once this process's calls are made (their work is done)."""
    import multiprocessing

    from rlspaace.errors import ClusterError

    pytest.importorskip("distributed")
    if "forkserver" not in multiprocessing.get_all_start_methods():
        pytest.skip("a cluster starts in the background only with a fork server")

    def refuse(n):
        raise OSError("no ports left")

    monkeypatch.setattr(parallel, "_local_cluster", refuse)
    done = []
    with pytest.raises(ClusterError, match="did not start .*no ports left"):
        with parallel.task_pool(workers=2, soon=True) as (starting, share):
            parallel.side_by_side(starting, [(done.append, (k,), {}) for k in range(2)], share)
    assert done in ([], [0])
