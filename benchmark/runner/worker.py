"""Job isolation: each job runs in a long-lived child process (`python -m benchmark worker`).

A fresh worker first sends `{"ready": true}` once its imports are done; its start-up (a second or more on a
loaded machine) is not charged to any job. The parent then sends one job as a JSON line and waits for one
JSON line back (a job with `"progress": true` may first send lines `{"progress": {...}}`: the colony's
iterations and best f1, f2 so far, for the planner). A job that overruns its hard limit, counted from
when it was sent, gets its worker killed (status `timeout`); a worker that dies (segfault, abort, out of
memory) leaves status `error` with its exit code; either way a fresh worker takes the next job, and the
rest of the benchmark carries on. Inside the worker, fd 1 is moved to a private descriptor for the protocol
and stray prints from solver libraries go to stderr.
"""

from __future__ import annotations

import json
import os
import queue
import signal
import subprocess
import sys
import threading
import time
import traceback

from solvers.aco import hooks

from .. import ROOT
from .jobs import execute

START_LIMIT = 300.0  # seconds a fresh worker may take to import everything before it is given up on


class WorkerProcess:
    """One child process that runs jobs one at a time."""

    def __init__(self):
        self.proc = None
        self.retired = False  # set by `retire`: no process is started any more
        self.lines: queue.Queue = queue.Queue()

    def _start(self) -> None:
        env = dict(
            os.environ, PYTHONPATH=os.pathsep.join(filter(None, [str(ROOT), os.environ.get("PYTHONPATH")]))
        )
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "benchmark", "worker"],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.DEVNULL,
            text=True,
            env=env,
            cwd=ROOT,
        )
        self.lines = queue.Queue()
        threading.Thread(target=self._read, args=(self.proc, self.lines), daemon=True).start()
        try:
            ready = self.lines.get(timeout=START_LIMIT)
        except queue.Empty:
            self.stop()
            raise RuntimeError(f"worker did not start within {START_LIMIT:g} s") from None
        if ready is None or not ready.startswith('{"ready"'):
            self.stop()
            raise RuntimeError("worker died while starting")

    @staticmethod
    def _read(proc, lines) -> None:
        for line in proc.stdout:
            lines.put(line)
        lines.put(None)  # EOF: the worker died

    def run(self, job: dict, on_progress=None) -> dict:
        """The job's result; `stop` from another thread (the planner's cancel) ends it as a dead worker."""
        retired = {"status": "error", "message": "worker retired", "wall_time": 0.0}
        if self.retired:
            return retired
        if self.proc is None or self.proc.poll() is not None:
            try:
                self._start()
            except RuntimeError as e:
                return {"status": "error", "message": str(e), "wall_time": 0.0}
            if self.retired:  # retired while it started: that process is not kept either
                self.stop()
                return retired
        proc, lines, t0 = self.proc, self.lines, time.perf_counter()
        try:
            proc.stdin.write(json.dumps(job) + "\n")
            proc.stdin.flush()
            while True:
                line = lines.get(timeout=max(0.0, job["hard_limit"] - (time.perf_counter() - t0)))
                if line is None or not line.startswith('{"progress"'):
                    break
                if on_progress is not None:
                    on_progress(json.loads(line)["progress"])
        except queue.Empty:
            self.stop()
            return {
                "status": "timeout",
                "message": f"killed after the hard limit of {job['hard_limit']:g} s",
                "wall_time": time.perf_counter() - t0,
            }
        except (BrokenPipeError, ValueError):  # ValueError: the pipe was closed by `stop`
            line = None
        if line is None:
            code = proc.wait()
            if self.proc is proc:
                self.proc = None
            name = signal.Signals(-code).name if code < 0 else f"exit code {code}"
            return {
                "status": "error",
                "message": f"worker died ({name})",
                "wall_time": time.perf_counter() - t0,
            }
        return json.loads(line)

    def stop(self) -> None:
        proc = self.proc
        if proc is not None and proc.poll() is None:
            proc.kill()
            proc.wait()
        self.proc = None

    def retire(self) -> None:
        """Stop for good, from any thread: a `run` after (or starting during) this starts no process."""
        self.retired = True
        self.stop()


def _progress_writer(out):
    def write(iterations: int, f1: float, f2: float) -> None:
        best = {"iterations": iterations, "f1": f1 if f1 < float("inf") else None,
                "f2": f2 if f2 < float("inf") else None}  # fmt: skip
        out.write(json.dumps({"progress": best}) + "\n")
        out.flush()

    return write


def worker_main() -> int:
    """The child's loop: a job per stdin line, a result per line on the protocol descriptor."""
    out = os.fdopen(os.dup(1), "w")
    os.dup2(2, 1)  # anything a library prints lands on stderr
    out.write(json.dumps({"ready": True}) + "\n")
    out.flush()
    for line in sys.stdin:
        job = json.loads(line)
        hooks.progress = _progress_writer(out) if job.get("progress") else None
        try:
            result = execute(job)
        except MemoryError:
            result = {"status": "error", "message": "MemoryError"}
        except Exception as e:  # a solver bug must not take the benchmark down
            result = {
                "status": "error",
                "message": f"{type(e).__name__}: {e}",
                "traceback": traceback.format_exc(limit=5),
            }
        out.write(json.dumps(result) + "\n")
        out.flush()
    return 0
