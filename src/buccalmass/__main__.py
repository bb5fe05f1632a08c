"""``python -m buccalmass`` and the ``buccalmass`` command: the command line of :mod:`buccalmass.cli`."""

import sys


def run() -> None:
    """The command's entry point: Ctrl-C handled from the first moment, a sweep's fork server
    started before the command line is parsed (:func:`buccalmass.sweeps.cluster.start_fork_server_early`),
    then :func:`buccalmass.cli.main`."""
    from .signals import acknowledge, install_handlers, interruption_in

    install_handlers()  # before the imports below (~1 s): Ctrl-C then is one line and 130 too
    try:
        from .sweeps.cluster import start_fork_server_early

        start_fork_server_early(sys.argv[1:])
        from .cli import main
    except BaseException as caught:
        exc = interruption_in(caught)
        if exc is None:
            raise
        acknowledge()
        print(f"buccalmass: {exc.message()}", file=sys.stderr)
        sys.exit(exc.exit_code)
    main()


if __name__ == "__main__":
    run()
