"""``python -m compare.batch``: the same as ``lightgap run``."""

import sys

from .command import main

sys.exit(main())
