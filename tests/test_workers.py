"""lfud.workers: jobs on worker processes come back in order, and failures say where they happened."""

from __future__ import annotations

import pytest

from lfud.workers import WorkerError, run_in_workers


def test_results_come_back_in_job_order_and_each_is_reported_once():
    jobs = [(pow, (2, k)) for k in range(7)]
    seen = []
    results = run_in_workers(jobs, 2, initializer=(abs, (-1,)), on_result=lambda index, value: seen.append((index, value)))
    assert results == [2**k for k in range(7)]
    assert sorted(seen) == list(enumerate(results))


def test_a_failing_job_raises_with_the_workers_traceback():
    with pytest.raises(WorkerError, match=r"(?s)job 1 failed in worker \d+:.*ValueError: invalid literal for int"):
        run_in_workers([(int, ("1",)), (int, ("x",))], 1)


def test_a_failing_initializer_stops_before_any_job():
    seen = []
    with pytest.raises(WorkerError, match=r"(?s)the initializer failed.*ZeroDivisionError"):
        run_in_workers([(abs, (-2,))], 2, initializer=(divmod, (1, 0)), on_result=lambda i, v: seen.append(i))
    assert seen == []
