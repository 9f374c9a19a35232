"""`python -m mtsp_mav` runs the command line."""
import sys

from .app.cli import main

sys.exit(main())
