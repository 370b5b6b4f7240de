"""Background jobs: one at a time, cancellable, errors reported; latest-request threads."""

from __future__ import annotations

import threading
import time

from workbench.app.worker import JobRunner, LatestRequest


def test_one_job_at_a_time_and_cancel():
    busy_log, started = [], threading.Event()
    runner = JobRunner(on_busy=busy_log.append)
    steps = []

    def long_job(should_stop):
        started.set()
        while not should_stop():
            steps.append(1)
            time.sleep(0.01)

    try:
        assert runner.submit("long", long_job)
        started.wait(5)
        assert runner.busy == "long"
        assert not runner.submit("other", lambda s: None)   # refused while busy
        runner.cancel()
        assert runner.wait_idle(5)
        assert runner.busy == "" and busy_log == ["long", ""] and steps
        assert runner.submit("again", lambda s: None) and runner.wait_idle(5)
    finally:
        runner.close()


def test_a_failing_job_is_reported_and_the_thread_lives_on():
    errors = []
    runner = JobRunner(on_error=lambda name, exc: errors.append((name, str(exc))))
    try:
        runner.submit("bad", lambda s: (_ for _ in ()).throw(ValueError("boom")))
        runner.wait_idle(5)
        assert errors == [("bad", "boom")]
        done = []
        runner.submit("good", lambda s: done.append(1))
        runner.wait_idle(5)
        assert done == [1]
    finally:
        runner.close()


def test_latest_request_skips_stale_requests():
    seen, gate = [], threading.Event()

    def work(req):
        gate.wait(5)
        seen.append(req)

    latest = LatestRequest(work)
    try:
        latest.ask(1)
        time.sleep(0.05)    # 1 is being worked on, blocked at the gate
        for k in (2, 3, 4):
            latest.ask(k)
        gate.set()
        deadline = time.time() + 5
        while not latest.idle() and time.time() < deadline:
            time.sleep(0.01)
        assert seen == [1, 4]
    finally:
        latest.close()
