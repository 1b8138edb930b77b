"""The batched env's thread team (bipedenv.team): every thread runs each job, errors reach the
caller, no run is lost or doubled whether the threads poll or sleep, and closing (or dropping)
the team stops its threads."""

from __future__ import annotations

import gc
import itertools
import threading
import time

import pytest

from bipedenv.team import Team


def _threads_of(team: Team) -> list[threading.Thread]:
    return list(team._threads)


@pytest.mark.parametrize("threads", [2, 3])
def test_every_thread_runs_each_job_the_caller_included(threads: int) -> None:
    team = Team(threads)
    try:
        assert team.threads == threads
        seen: list[int] = []
        lock = threading.Lock()

        def job() -> None:
            with lock:
                seen.append(threading.get_ident())

        for _ in range(50):
            seen.clear()
            team.run(job)
            assert len(seen) == threads
            assert len(set(seen)) == threads
            assert threading.get_ident() in seen
    finally:
        team.close()


@pytest.mark.parametrize("polls", [None, 1])  # None: the measured budget; 1: always sleep
def test_no_run_is_lost_or_doubled(polls: int | None) -> None:
    team = Team(3)
    if polls is not None:
        team._state.polls = polls
    try:
        counter = itertools.count()
        runs = 2000
        for r in range(runs):
            team.run(lambda: next(counter))
            if r % 500 == 0:  # a gap longer than the polling budget: the workers sleep
                time.sleep(0.002)
        assert next(counter) == 3 * runs
    finally:
        team.close()


def test_a_slow_share_is_waited_for() -> None:
    team = Team(2)
    try:
        done: list[str] = []

        def job() -> None:
            if threading.current_thread().name.startswith("bipedenv-"):
                time.sleep(0.01)  # far beyond the polling budget: the caller must sleep-wait
                done.append("worker")
            else:
                done.append("caller")

        team.run(job)
        assert sorted(done) == ["caller", "worker"]
    finally:
        team.close()


def test_errors_reach_the_caller_and_the_team_goes_on() -> None:
    team = Team(2)
    try:
        def worker_fails() -> None:
            if threading.current_thread().name.startswith("bipedenv-"):
                raise ValueError("bad row 3")

        with pytest.raises(ValueError, match="bad row 3"):
            team.run(worker_fails)

        def caller_fails() -> None:
            if threading.current_thread() is threading.main_thread():
                raise KeyError("caller")

        with pytest.raises(KeyError, match="caller"):
            team.run(caller_fails)
        counter = itertools.count()
        team.run(lambda: next(counter))
        assert next(counter) == 2
    finally:
        team.close()


def test_close_stops_the_threads_and_refuses_runs() -> None:
    team = Team(3)
    threads = _threads_of(team)
    assert all(t.is_alive() for t in threads)
    team.close()
    assert team.closed
    assert not any(t.is_alive() for t in threads)
    team.close()  # twice is fine
    with pytest.raises(RuntimeError, match="closed"):
        team.run(lambda: None)


def test_dropping_the_team_stops_its_threads() -> None:
    team = Team(2)
    team.run(lambda: None)
    threads = _threads_of(team)
    del team
    gc.collect()
    for t in threads:
        t.join(timeout=5)
    assert not any(t.is_alive() for t in threads)


def test_a_team_needs_two_threads() -> None:
    with pytest.raises(ValueError, match="at least 2 threads, got 1"):
        Team(1)
