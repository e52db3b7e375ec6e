"""``python -m ringrail``: the same as the ``ringrail`` command."""

import sys

from ringrail.cli import main

sys.exit(main())
