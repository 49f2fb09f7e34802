"""``python -m layoutopt.cli``: the ``layoutopt`` command."""

from layoutopt.cli import entry

entry()
