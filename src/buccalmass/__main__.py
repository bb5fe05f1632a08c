"""``python -m buccalmass``: the same command line as ``buccalmass``."""

import sys

from .signals import acknowledge, install_handlers, interruption_in

install_handlers()  # before the imports below (~1 s): Ctrl-C then is one line and 130 too
try:
    from .cli import main
except BaseException as caught:
    exc = interruption_in(caught)
    if exc is None:
        raise
    acknowledge()
    print(f"buccalmass: {exc.message()}", file=sys.stderr)
    sys.exit(exc.exit_code)

main()
