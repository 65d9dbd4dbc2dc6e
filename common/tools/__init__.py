"""Tools a person runs against a live deployment: ``tandem topics``, ``echo``, ``status``,
``send``, ``params``. Each module is one subcommand with ``main(argv) -> int``; they share
:mod:`common.tools.connect` (the ``--endpoint`` / ``--root`` options and the session)."""
