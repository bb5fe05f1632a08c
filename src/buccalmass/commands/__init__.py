"""The bodies of the ``buccalmass`` commands: one module per command, each with a ``run``.

:mod:`buccalmass.cli` declares every command's options and calls ``run`` of the module of the
same name with them; ``run`` checks all of the input before any work, calls the package, writes
the output (atomically) and prints the command's lines.  :mod:`.common` holds what several
commands share (``--set``/``--params``, output names, the compile notice).  A module's name is
the command's, with ``-`` as ``_`` (``timing_map``), and ``continuation`` for ``buccalmass
continue`` (``continue`` is a Python keyword).
"""
