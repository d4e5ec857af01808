"""``python3 -m rrins_mj ...`` is the same as the ``rrins-mj`` console script."""

import sys

from .cli import main

sys.exit(main())
