"""``python -m compare``: the ``lightgap`` command line."""

import sys

from .cli import main

sys.exit(main())
