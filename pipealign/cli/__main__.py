"""``python -m pipealign.cli``: the same as the ``pipealign`` command."""

import sys

from pipealign.cli import console_main as main

if __name__ == "__main__":  # a documentation tool that imports every module runs nothing
    sys.exit(main())
