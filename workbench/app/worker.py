"""Background work for the workbench: one job at a time, cancellable, never in a GUI callback.

:class:`JobRunner` owns one thread. :meth:`JobRunner.submit` hands it a named job (a function
of a ``should_stop`` callable) and returns at once; the UI stays responsive, several browsers
stay independent of it (a job belongs to the server, not to the client that started it),
and a browser that disconnects does not stop it. While a job runs, another submit is refused
(False); :meth:`JobRunner.cancel` asks the running job to stop at its next check.

A job that raises is reported to ``on_error(name, exc)`` and the thread carries on.
:class:`LatestRequest` is the other pattern: a thread that only ever works on the most
recent request (the frame the user is looking at now), dropping stale ones.
"""

from __future__ import annotations

import logging
import queue
import threading
from typing import Any, Callable

__all__ = ["JobRunner", "LatestRequest"]

log = logging.getLogger(__name__)

Job = Callable[[Callable[[], bool]], None]


class JobRunner:
    """One background thread running named jobs one at a time (module docstring).

    Parameters
    ----------
    on_busy : callable
        ``on_busy(name)`` when a job starts and ``on_busy("")`` when it ends.
    on_error : callable
        ``on_error(name, exc)`` when a job raises.
    """

    def __init__(self, *, on_busy: Callable[[str], None] = lambda name: None,
                 on_error: Callable[[str, BaseException], None] = lambda name, exc: None) -> None:
        self._on_busy = on_busy
        self._on_error = on_error
        self._queue: queue.Queue[tuple[str, Job] | None] = queue.Queue()
        self._cancel = threading.Event()
        self._lock = threading.Lock()
        self._running = ""
        self._idle = threading.Event()
        self._idle.set()
        self._thread = threading.Thread(target=self._run, name="fieldtrack-jobs", daemon=True)
        self._thread.start()

    @property
    def busy(self) -> str:
        """Name of the running (or queued) job, "" when idle."""
        with self._lock:
            return self._running

    def submit(self, name: str, job: Job) -> bool:
        """Run ``job(should_stop)`` in the background; False (and nothing done) when busy."""
        with self._lock:
            if self._running:
                return False
            self._running = name
            self._idle.clear()
        self._cancel.clear()
        self._queue.put((name, job))
        return True

    def cancel(self) -> None:
        """Ask the running job to stop (it checks ``should_stop()``)."""
        self._cancel.set()

    def wait_idle(self, timeout: float | None = None) -> bool:
        """Block until no job runs; False on timeout."""
        return self._idle.wait(timeout)

    def close(self, timeout: float = 10.0) -> None:
        """Cancel the running job and end the thread."""
        self.cancel()
        self._queue.put(None)
        self._thread.join(timeout=timeout)

    def _run(self) -> None:
        while True:
            item = self._queue.get()
            if item is None:
                return
            name, job = item
            self._on_busy(name)
            try:
                job(self._cancel.is_set)
            except Exception as exc:  # noqa: BLE001 - reported to the user; the thread lives on
                log.exception("workbench job %r failed", name)
                self._on_error(name, exc)
            finally:
                with self._lock:
                    self._running = ""
                self._idle.set()
                self._on_busy("")


class LatestRequest:
    """A thread that calls ``work(request)`` on the most recent :meth:`ask` only."""

    def __init__(self, work: Callable[[Any], None], *, name: str = "fieldtrack-latest",
                 on_error: Callable[[BaseException], None] = lambda exc: None) -> None:
        self._work = work
        self._on_error = on_error
        self._want: Any = None
        self._has = False
        self._cond = threading.Condition()
        self._closed = False
        self._busy = False
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)
        self._thread.start()

    def ask(self, request: Any) -> None:
        """Replace any pending request by ``request``."""
        with self._cond:
            self._want, self._has = request, True
            self._cond.notify()

    def idle(self) -> bool:
        """Nothing pending and nothing running."""
        with self._cond:
            return not self._has and not self._busy

    def close(self, timeout: float = 10.0) -> None:
        with self._cond:
            self._closed = True
            self._cond.notify()
        self._thread.join(timeout=timeout)

    def _run(self) -> None:
        while True:
            with self._cond:
                while not self._has and not self._closed:
                    self._cond.wait()
                if self._closed:
                    return
                request, self._has, self._busy = self._want, False, True
            try:
                self._work(request)
            except Exception as exc:  # noqa: BLE001 - reported; the thread lives on
                log.exception("workbench background request failed")
                self._on_error(exc)
            finally:
                with self._cond:
                    self._busy = False
