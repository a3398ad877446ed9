"""``python -m tensegrity_mj``: the ``tensegrity-mj`` command."""

import sys

from .cli import main

sys.exit(main())
