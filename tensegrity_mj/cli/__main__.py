"""``python -m tensegrity_mj.cli``: the ``tensegrity-mj`` command."""

import sys

from . import main

sys.exit(main())
