"""``python -m aeroio``: the same as the ``aeroio`` console script."""

import sys

from aeroio.cli import main

sys.exit(main())
