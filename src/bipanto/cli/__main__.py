"""``python -m bipanto.cli``."""

import sys

from . import main

sys.exit(main())
