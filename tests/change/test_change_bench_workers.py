"""The change benchmark's job runner: results in job order whatever the process count."""

from __future__ import annotations

import os
import time

import pytest

from dovsg.eval.change_bench import in_order


def _slow_square(x: int, delay: float) -> tuple[int, int]:
    time.sleep(delay)
    return x * x, os.getpid()


def _fails_on_two(x: int) -> int:
    if x == 2:
        raise RuntimeError("job 2 broke")
    return x


def test_results_come_back_in_job_order_from_several_processes() -> None:
    # the first job is the slowest, so it finishes last
    jobs = [(0, 0.6), (1, 0.0), (2, 0.0), (3, 0.1)]
    seen: list[int] = []
    out = in_order(_slow_square, jobs, 2, lambda i, r: seen.append(i))
    assert [v for v, _ in out] == [0, 1, 4, 9]
    assert sorted(seen) == [0, 1, 2, 3]
    assert seen[-1] == 0  # reported as it finished, not in job order
    assert len({pid for _, pid in out}) == 2
    assert os.getpid() not in {pid for _, pid in out}


def test_one_worker_runs_in_this_process_and_accepts_closures() -> None:
    base = 10
    out = in_order(lambda x: x + base, [(1,), (2,)], 1)
    assert out == [11, 12]


def test_a_failing_job_raises_and_bad_worker_counts_are_refused() -> None:
    with pytest.raises(RuntimeError, match="job 2 broke"):
        in_order(_fails_on_two, [(1,), (2,), (3,)], 2)
    with pytest.raises(ValueError, match="workers must be >= 1"):
        in_order(_fails_on_two, [(1,)], 0)
