"""``python -m layoutopt.cli``: the ``layoutopt`` command."""

import sys

from layoutopt.cli import main

sys.exit(main())
