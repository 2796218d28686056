"""`python -m spool` is the `spool` command."""

import sys

from .cli import main

sys.exit(main())
