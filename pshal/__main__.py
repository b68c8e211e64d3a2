"""``python -m pshal``: the ``pshal`` command."""

import sys

from pshal.tools.cli import main

sys.exit(main())
