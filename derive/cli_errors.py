"""How every command line answers bad input: one line on stderr naming the key, the value and what was
expected (the error's own message), and exit status 2; never a traceback for the user's mistakes."""

from __future__ import annotations

import sys
from collections.abc import Callable


def refuse(err: BaseException) -> int:
    """Print ``error: <err>`` on stderr; the exit status of a refusal, 2."""
    print(f"error: {err}", file=sys.stderr)
    return 2


def one_line_errors(call: Callable[[], int], *errors: type[BaseException]) -> int:
    """call()'s exit status, or refuse(err) for an error of the given kinds."""
    try:
        return call()
    except errors as err:
        return refuse(err)
