"""``python -m fracctl`` is the ``fracctl`` command."""

import sys

from .cli import main

sys.exit(main())
