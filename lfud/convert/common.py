"""What the three conversion tools share: their error type, the output-over-input check and the command-line runner."""

from __future__ import annotations

import logging
import sys
from collections.abc import Callable, Sequence
from pathlib import Path

from lfud.errors import InputError, OutputError

#: The tools' progress notes (resampling, rates): shown on stderr by :func:`run_cli`.
log = logging.getLogger("lfud.convert")

#: Longest list of problems shown in one error.
MAX_PROBLEMS = 20


def some(names: Sequence[str], limit: int = 10) -> str:
    """``names`` as a list for a message, the first ``limit`` of them and how many more."""
    shown = ", ".join(repr(n) for n in names[:limit])
    return f"[{shown}{f', ... and {len(names) - limit} more' if len(names) > limit else ''}]"


class ConversionError(InputError):
    """Bad input to a conversion tool; ``problems`` lists every problem found, one line each."""

    def __init__(self, problems: Sequence[str]):
        self.problems = list(problems)
        shown = self.problems[:MAX_PROBLEMS]
        more = len(self.problems) - len(shown)
        super().__init__("\n".join(shown + ([f"... and {more} more problems"] if more > 0 else [])))


def refuse_output_over(output: Path, inputs: Sequence[Path], what: str) -> None:
    """The output must not be, contain, or lie inside any input (``overwrite`` would delete it)."""
    out = output.resolve()
    for item in inputs:
        src = Path(item).resolve()
        if out == src or out in src.parents or src in out.parents:
            raise ConversionError([f"output {output} overlaps the {what} {item}; choose an output folder outside it"])


def run_cli(prog: str, body: Callable[[], None]) -> int:
    """Run a CLI body; user errors print ``prog: error: ...`` (one line per problem, no traceback) and give status 2."""
    # Our own progress notes (resampling, rates) to stderr; lerobot's INFO chatter stays hidden.
    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(logging.Formatter(f"{prog}: %(message)s"))
    previous_level, previous_propagate = log.level, log.propagate
    log.addHandler(handler)
    log.setLevel(logging.INFO)
    log.propagate = False
    try:
        body()
    except ConversionError as err:
        for problem in str(err).splitlines():
            print(f"{prog}: error: {problem}", file=sys.stderr)
        return 2
    except (InputError, FileExistsError, FileNotFoundError, OutputError) as err:  # DatasetError, a labels file's error, ...
        print(f"{prog}: error: {err}", file=sys.stderr)
        return 2
    finally:
        log.removeHandler(handler)
        log.setLevel(previous_level)
        log.propagate = previous_propagate
    return 0
