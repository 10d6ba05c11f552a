"""``python -m bipanto`` runs the command-line interface."""

import sys

from bipanto.cli import main

sys.exit(main())
