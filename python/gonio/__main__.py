"""`python -m gonio`: the `gonio` command."""

import sys

from gonio.cli import main

sys.exit(main())
