"""The ``pvcell`` console script's first module: SIGINT and SIGTERM are handled from the first instant.

:mod:`comparisons.cli` imports numpy, and its first command imports scipy,
scikit-fem and the scenes, which takes about a second and can compile with
numba.  Python's own SIGINT handler raises ``KeyboardInterrupt`` wherever that
work is, which would print a traceback from inside an import, and SIGTERM
would kill the process on the spot.  This module imports nothing but the
standard library and :mod:`comparisons.interrupts` (itself stdlib only), so it
installs :func:`comparisons.interrupts.handling`'s handler within
milliseconds of the interpreter's start, and only then imports the CLI.  An
interrupt before the CLI has taken over ends in the CLI's own one line,
``pvcell: interrupted (SIGINT)``, with exit code 130 (143 for SIGTERM), and
that line is the last on stderr.
"""

from __future__ import annotations

import sys
from typing import Sequence

from comparisons import interrupts


def main(argv: Sequence[str] | None = None) -> int:
    """Run :func:`comparisons.cli.main` with the signals handled from before its imports."""
    try:
        with interrupts.handling():
            from comparisons import cli

            return cli.main(argv)
    except KeyboardInterrupt as interrupt:
        # Only an interrupt that came before cli.main took over reaches here: cli.main turns
        # its own into a return code.  A numba compilation cut short may leave finalizers that
        # would print after this line.
        interrupts.silence_finalizers()
        if "comparisons.progress" in sys.modules:
            sys.modules["comparisons.progress"].close_open_bars()
        name = str(interrupt) if isinstance(interrupt, interrupts.Interrupted) else "SIGINT"
        sys.stderr.write(f"pvcell: interrupted ({name})\n")
        sys.stderr.flush()
        return interrupts.exit_code(interrupt)


if __name__ == "__main__":
    sys.exit(main())
