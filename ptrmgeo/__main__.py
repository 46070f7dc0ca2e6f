"""``python -m ptrmgeo``."""

import sys

from ptrmgeo.cli import main

sys.exit(main())
