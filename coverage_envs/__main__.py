"""``python -m coverage_envs`` runs the command line."""

import sys

from coverage_envs.cli import main

sys.exit(main())
