"""Worker processes for independent jobs (MCMC chains, replay trials): ``python -m lfud.workers <parent pid>``.

:func:`run_in_workers` starts each worker as a plain subprocess rather than through
``multiprocessing``: a ``spawn`` child re-imports the parent's ``__main__`` module, which for the
console apps means torch and lerobot (seconds per worker) before the first job. A worker imports
only this module, then whatever the jobs' functions need when it unpickles them.

Protocol (pickle over the standard streams): the parent writes first the ``initializer``
(``None`` or ``(function, args)``, called once), then one job per message, ``(function, args)``;
the worker answers the initializer and each job with ``("ok", value)`` or ``("error", traceback
text)``, and exits at end of input. Anything a job prints goes to stderr, so stdout carries only
the answers. A worker whose parent dies (killed, so it never closes the input) exits within a
second instead of finishing its job.
"""

from __future__ import annotations

import os
import pickle
import queue
import subprocess
import sys
import threading
import time
import traceback
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

#: a job: a function importable at module level (so that it pickles) and its positional arguments
Job = tuple[Callable[..., Any], tuple]


class WorkerError(RuntimeError):
    """A job (or the initializer) raised in a worker process, or a worker died; the message has its traceback."""


def run_in_workers(jobs: Sequence[Job], n_workers: int, *, initializer: Job | None = None,
                   on_result: Callable[[int, Any], None] | None = None) -> list[Any]:
    """Run ``jobs`` on ``n_workers`` fresh worker processes; their results in job order.

    Each worker calls ``initializer`` once (e.g. to build a simulator it keeps in a module
    global for its jobs), then takes the next job as soon as it has finished one.
    ``on_result(index, value)`` is called in the parent as each job's result arrives (in any order,
    one call at a time). The workers get :func:`worker_environment`.

    Raises:
        WorkerError: the first job or initializer that raised, with the worker's traceback; the
            other workers stop after their current job.
    """
    pending: queue.Queue[int] = queue.Queue()
    for index in range(len(jobs)):
        pending.put(index)
    results: list[Any] = [None] * len(jobs)
    errors: list[str] = []
    report = threading.Lock()
    command = [sys.executable, "-m", "lfud.workers", str(os.getpid())]
    env = worker_environment()

    def serve() -> None:
        with subprocess.Popen(command, stdin=subprocess.PIPE, stdout=subprocess.PIPE, env=env) as worker:

            def ask(message: Any, what: str) -> tuple[bool, Any]:
                pickle.dump(message, worker.stdin, protocol=pickle.HIGHEST_PROTOCOL)
                worker.stdin.flush()
                try:
                    status, payload = pickle.load(worker.stdout)
                except EOFError:
                    errors.append(f"worker {worker.pid} exited with code {worker.wait()} before answering {what}")
                    return False, None
                if status != "ok":
                    errors.append(f"{what} failed in worker {worker.pid}:\n{payload}")
                    return False, None
                return True, payload

            try:
                if not ask(initializer, "the initializer")[0]:
                    return
                while not errors:
                    try:
                        index = pending.get_nowait()
                    except queue.Empty:
                        break
                    ok, value = ask(jobs[index], f"job {index}")
                    if not ok:
                        break
                    results[index] = value
                    if on_result is not None:
                        with report:
                            on_result(index, value)
            finally:
                worker.stdin.close()

    threads = [threading.Thread(target=serve, daemon=True) for _ in range(max(1, min(n_workers, len(jobs))))]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    if errors:
        raise WorkerError(errors[0])
    return results


def worker_environment() -> dict[str, str]:
    """This process's environment with one BLAS/OpenMP/numba thread per worker (the workers are the
    parallelism), and this process's copy of ``lfud`` importable first."""
    env = dict(os.environ)
    for name in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
        env[name] = "1"
    package_root = str(Path(__file__).resolve().parents[1])
    env["PYTHONPATH"] = os.pathsep.join([package_root, *filter(None, [env.get("PYTHONPATH")])])
    return env


def _exit_when_orphaned(parent: int, interval: float = 0.5) -> None:
    """End this process once ``parent`` is no longer its parent: nobody is left to read the answers."""
    while os.getppid() == parent:
        time.sleep(interval)
    os._exit(1)


def main() -> None:
    # the parent passes its pid: one killed before this line ran would already have been replaced by init
    parent = int(sys.argv[1]) if len(sys.argv) > 1 else os.getppid()
    threading.Thread(target=_exit_when_orphaned, args=(parent,), daemon=True).start()
    answers = os.fdopen(os.dup(sys.stdout.fileno()), "wb")
    os.dup2(sys.stderr.fileno(), sys.stdout.fileno())  # stray prints must not corrupt the answer stream
    messages = sys.stdin.buffer
    while True:
        try:
            message = pickle.load(messages)  # imports the modules the function and its arguments need
            if message is None:  # no initializer
                answer = ("ok", None)
            else:
                function, args = message
                answer = ("ok", function(*args))
        except EOFError:
            return
        except BaseException:  # noqa: BLE001 - reported to the parent, which raises
            answer = ("error", traceback.format_exc())
        pickle.dump(answer, answers, protocol=pickle.HIGHEST_PROTOCOL)
        answers.flush()


if __name__ == "__main__":
    main()
