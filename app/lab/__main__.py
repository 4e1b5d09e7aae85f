"""`python -m app.lab` (the same as `python -m app`)."""

import sys

from .server import main

sys.exit(main())
