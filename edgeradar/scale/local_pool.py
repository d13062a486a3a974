"""A pool of local worker processes that knows which item each worker holds.

``concurrent.futures.ProcessPoolExecutor`` fails every pending item when one worker dies
(``BrokenProcessPool``) and cannot say whose item killed it. Here each worker gets one item
at a time over its own pipe, so a worker that dies (killed, out of memory) costs exactly its
item: the item goes back to the queue (at most ``retries`` times) and a new worker takes the
dead one's place. An exception raised by ``fn`` is the item's own failure: it comes back as
:class:`~.failures.ItemFailed` and the worker goes on.

Workers are started with ``spawn`` (a fresh interpreter: nothing of the driver's torch or
OpenMP state is inherited) and ignore Ctrl-C; the driver stops them. Each worker's intra-op
threads are limited to its share of the cores (cores // N) so that N workers do not
oversubscribe them; the function arrives pickled and is unpickled only after the limit is set,
since torch reads it when its module is imported.
"""

from __future__ import annotations

import collections
import contextlib
import multiprocessing
import os
import pickle
import signal
import sys
import threading
from multiprocessing.connection import wait
from typing import Any, Callable, Sequence

from .failures import ItemFailed, reason_of

THREAD_VARIABLES = ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS")


def _worker_main(conn, fn_pickled: bytes, threads: int) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    for var in THREAD_VARIABLES:  # before fn's module imports torch / numpy, which read them once
        os.environ[var] = str(threads)
    fn = pickle.loads(fn_pickled)
    if "torch" in sys.modules:  # imported before (by this module's package): set its pool too
        sys.modules["torch"].set_num_threads(threads)
    while True:
        msg = conn.recv()
        if msg is None:
            return
        index, item = msg
        try:
            conn.send((index, True, fn(item)))
        except Exception as exc:  # the item's own failure: reported, the worker goes on
            conn.send((index, False, reason_of(exc)))


@contextlib.contextmanager
def _sigint_ignored():
    if threading.current_thread() is not threading.main_thread():  # signal handlers belong to the main thread
        yield
        return
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


class _Worker:
    def __init__(self, ctx, fn_pickled: bytes, threads: int):
        self.conn, child = ctx.Pipe()
        self.process = ctx.Process(target=_worker_main, args=(child, fn_pickled, threads), daemon=True)
        with _sigint_ignored():  # inherited through exec: a Ctrl-C while the worker imports leaves no traceback
            self.process.start()
        child.close()
        self.index: int | None = None  # the item it holds

    def give(self, index: int, item: Any) -> None:
        self.index = index
        self.conn.send((index, item))

    def stop(self, timeout: float = 5.0) -> None:
        try:
            self.conn.send(None)
        except (OSError, ValueError):
            pass
        self.process.join(timeout)
        if self.process.is_alive():
            self.process.kill()
            self.process.join()
        self.conn.close()


def map_local_pool(fn: Callable, items: Sequence, workers: int, names: Sequence[str], retries: int,
                   on_done: Callable[[int, Any], None]) -> int:
    """Run ``fn`` on every item in ``workers`` processes; ``on_done(index, result_or_ItemFailed)`` in the driver.

    Returns the number of worker processes started (replacements included).
    """
    ctx = multiprocessing.get_context("spawn")
    threads = max(1, (os.cpu_count() or 1) // workers)
    fn = pickle.dumps(fn)  # unpickled by the worker after it has limited its threads
    queue = collections.deque(range(len(items)))
    deaths = [0] * len(items)
    pool = [_Worker(ctx, fn, threads) for _ in range(min(workers, len(items)))]
    started = len(pool)
    remaining = len(items)
    try:
        while remaining:
            for k, w in enumerate(pool):
                if w.index is None and queue:
                    if not w.process.is_alive():  # died after its last result: replace it before giving it more
                        w.stop()
                        pool[k] = w = _Worker(ctx, fn, threads)
                        started += 1
                    i = queue.popleft()
                    w.give(i, items[i])
            busy = [w for w in pool if w.index is not None]
            ready = set(wait([w.conn for w in busy] + [w.process.sentinel for w in busy]))
            for w in busy:
                if w.conn in ready:
                    try:
                        index, ok, value = w.conn.recv()
                    except (EOFError, OSError):  # died while sending: treated below as a death
                        pass
                    else:
                        w.index = None
                        remaining -= 1
                        on_done(index, value if ok else ItemFailed(index, names[index], value))
                        continue
                if w.process.sentinel in ready or not w.process.is_alive():
                    i = w.index
                    w.process.join()
                    code = w.process.exitcode
                    w.conn.close()
                    if i is not None:
                        deaths[i] += 1
                        if deaths[i] > retries:
                            remaining -= 1
                            on_done(i, ItemFailed(i, names[i], f"its worker process died {deaths[i]} times "
                                                               f"(last exit code {code}); not retried again"))
                        else:
                            queue.appendleft(i)
                    if queue:
                        pool[pool.index(w)] = _Worker(ctx, fn, threads)
                        started += 1
                    else:
                        pool.remove(w)
    finally:
        for w in pool:
            if w.index is not None:  # interrupted: do not wait for its item
                w.process.kill()
            w.stop()
    return started
