"""Subcommands of the ``tactile-glances`` command line (see :mod:`core.cli`)."""
