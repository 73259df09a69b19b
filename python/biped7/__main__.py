"""``python -m biped7``: the command line (:mod:`biped7.cli`)."""
import sys

from .cli import main

sys.exit(main())
