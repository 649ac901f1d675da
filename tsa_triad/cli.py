"""``tsa-triad``: ``python -m derive``'s subcommands, and ``python -m validate``'s under ``validate``."""

from __future__ import annotations

import sys


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv and argv[0] == "validate":
        from validate.__main__ import main as validate_main

        return validate_main(argv[1:], prog="tsa-triad validate")
    from derive.__main__ import main as derive_main

    return derive_main(argv, prog="tsa-triad")


if __name__ == "__main__":
    sys.exit(main())
