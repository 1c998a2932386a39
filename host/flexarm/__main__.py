"""`python -m flexarm` is the `flexarm` command."""

import sys

from flexarm.cli import main

sys.exit(main())
