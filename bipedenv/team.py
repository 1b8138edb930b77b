"""A team of threads that runs one job at a time on all of them: the batched env's workers.

:class:`Team` keeps ``threads - 1`` worker threads; :meth:`Team.run` runs a job on each of them
and on the calling thread at once and returns when all are done. A batch step of the batched
env is one such run (each thread takes the next env from a shared counter), so the hand-over
costs count once per batch step: with a thread pool, a submit, a wake-up and a result per
thread per step; here one lock per worker, and the caller works instead of waiting.

The hand-over is a lock each way, but a thread sleeping on a lock takes tens of microseconds
to wake on a VM. So each side first polls a shared counter without the GIL for a short while
(:data:`SPIN_SECONDS`): a worker between two batch steps, and the caller once its own share
is done. The locks alone decide what runs when; the polling only finds them free sooner.
"""

from __future__ import annotations

import threading
import time
import weakref
from collections.abc import Callable

import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.core.extending import intrinsic

__all__ = ["SPIN_SECONDS", "Team"]

# How long a waiting thread polls before it sleeps: longer than the gap between batch steps of
# a training loop's env calls (a policy forward), short enough to leave the core to others.
SPIN_SECONDS = 200e-6


@intrinsic
def _load_acquire(typingctx, addr):  # type: ignore[no-untyped-def]
    """The int64 at integer address ``addr``, an atomic acquire load (re-read at every call:
    the compiler may not hoist it out of a polling loop)."""
    sig = types.int64(types.int64)

    def codegen(context, builder, signature, args):  # type: ignore[no-untyped-def]
        ptr = builder.inttoptr(args[0], ir.IntType(64).as_pointer())
        return builder.load_atomic(ptr, ordering="acquire", align=8)

    return sig, codegen


@njit(cache=True, nogil=True)
def _poll(addr: int, seen: int, polls: int) -> bool:
    """Whether the int64 at ``addr`` differs from ``seen`` within ``polls`` reads (no GIL)."""
    for _ in range(polls):
        if _load_acquire(addr) != seen:
            return True
    return False


_POLLS: list[int] = []  # reads per SPIN_SECONDS, measured once per process


def _polls() -> int:
    if not _POLLS:
        cell = np.zeros(1, dtype=np.int64)
        _poll(cell.ctypes.data, 0, 10)  # compile / load from the cache
        n, start = 200_000, time.perf_counter()
        _poll(cell.ctypes.data, 0, n)
        per_read = max((time.perf_counter() - start) / n, 1e-10)
        _POLLS.append(max(1, int(SPIN_SECONDS / per_read)))
    return _POLLS[0]


class _State:
    """What the worker threads share (not the team itself, so dropping the team stops them):
    the job, one start and one done lock per worker, their errors, and the counters polled
    (``counters[0]``: the run number; ``counters[1 + k]``: the last run worker k finished)."""

    def __init__(self, workers: int, polls: int) -> None:
        self.job: Callable[[], None] | None = None
        self.go = [threading.Lock() for _ in range(workers)]
        self.done = [threading.Lock() for _ in range(workers)]
        for lock in (*self.go, *self.done):
            lock.acquire()  # held: a worker waits on its go lock, the caller on done
        self.errors: list[BaseException | None] = [None] * workers
        self.counters = np.zeros(1 + workers, dtype=np.int64)
        self.polls = polls
        self.stop = False


def _serve(state: _State, k: int) -> None:
    go, done = state.go[k], state.done[k]
    counters = state.counters
    run_addr = counters.ctypes.data
    last = 0  # runs done: each go lock taken is one run
    while True:
        _poll(run_addr, last, state.polls)  # the next run may come at once: don't sleep yet
        go.acquire()
        if state.stop:
            done.release()
            return
        last += 1
        try:
            state.job()  # type: ignore[misc]
        except BaseException as err:  # handed to the caller, raised there
            state.errors[k] = err
        done.release()
        counters[1 + k] = last  # after the release: a poller that sees it finds done free


def _stop(state: _State, threads: list[threading.Thread]) -> None:
    if state.stop:
        return
    state.stop = True
    for go in state.go:
        go.release()
    for done in state.done:
        done.acquire()
    for thread in threads:
        if thread is not threading.current_thread():
            thread.join()


class Team:
    """``threads - 1`` worker threads and the calling thread, running one job together."""

    def __init__(self, threads: int) -> None:
        if threads < 2:
            raise ValueError(f"a team needs at least 2 threads, got {threads!r}")
        self._state = state = _State(threads - 1, _polls())
        self._threads = [threading.Thread(target=_serve, args=(state, k), daemon=True,
                                          name=f"bipedenv-{k + 1}") for k in range(threads - 1)]
        for thread in self._threads:
            thread.start()
        self._finalizer = weakref.finalize(self, _stop, state, self._threads)

    @property
    def threads(self) -> int:
        """Threads that run each job, the caller's included."""
        return len(self._threads) + 1

    def run(self, job: Callable[[], None]) -> None:
        """``job()`` on every thread of the team at once, the caller's included; returns when
        all have finished, re-raising the first error (the caller's first)."""
        state = self._state
        if state.stop:
            raise RuntimeError("this thread team is closed")
        counters = state.counters
        state.job = job
        for go in state.go:
            go.release()
        run = int(counters[0]) + 1
        counters[0] = run  # after the releases: a polling worker finds its go lock free
        errors: list[BaseException | None] = [None]
        try:
            job()
        except BaseException as err:
            errors[0] = err
        finally:
            base = counters.ctypes.data
            for k, done in enumerate(state.done):
                _poll(base + 8 * (1 + k), run - 1, state.polls)
                done.acquire()
            state.job = None
            errors += state.errors
            state.errors = [None] * len(state.errors)
        for err in errors:
            if err is not None:
                raise err

    def close(self) -> None:
        """Stop and join the worker threads (also done when the team is garbage-collected)."""
        self._finalizer()

    @property
    def closed(self) -> bool:
        return self._state.stop
