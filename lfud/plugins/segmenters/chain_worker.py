"""Worker process for parallel MCMC chains: ``python -m lfud.plugins.segmenters.chain_worker``.

Started by :func:`lfud.plugins.segmenters.chains.run_chains` (with the parent's pid as its argument) as a plain subprocess rather than
through ``multiprocessing``: a ``spawn`` child re-imports the parent's ``__main__`` module, which for
the console apps means torch and lerobot (seconds per worker) before the first sweep. This process
imports only the segmenter package (numpy, scipy, numba with its on-disk cache).

Protocol (pickle over the standard streams): the parent writes one job per message,
``(chain_factory, factory_kwargs, seed_sequence, num_iterations, position, progress, keep_sweeps)``; the worker
answers each with ``("ok", ChainResult)`` or ``("error", traceback text)``, and exits at end of input.
Anything the sampler prints goes to stderr, so stdout carries only the answers. A worker whose parent
dies (killed, so it never closes the input) exits within a second instead of finishing its chain.
"""

from __future__ import annotations

import os
import pickle
import sys
import threading
import time
import traceback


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
    jobs = sys.stdin.buffer
    from lfud.plugins.segmenters.chains import run_one_chain

    while True:
        try:
            job = pickle.load(jobs)
        except EOFError:
            return
        try:
            answer = ("ok", run_one_chain(*job))
        except BaseException:  # noqa: BLE001 - reported to the parent, which raises
            answer = ("error", traceback.format_exc())
        pickle.dump(answer, answers, protocol=pickle.HIGHEST_PROTOCOL)
        answers.flush()


if __name__ == "__main__":
    main()
