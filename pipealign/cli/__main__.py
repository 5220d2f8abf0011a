"""``python -m pipealign.cli``: the same as the ``pipealign`` command."""

import sys

from pipealign.cli import main

sys.exit(main())
