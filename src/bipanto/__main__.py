"""``python -m bipanto`` runs the command-line interface."""

import sys

from bipanto.cli import main

if __name__ == "__main__":  # not on import (e.g. by Sphinx autodoc)
    sys.exit(main())
