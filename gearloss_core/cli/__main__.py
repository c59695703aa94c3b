"""``python -m gearloss_core.cli``: the ``gearloss`` command (the package's registry of
subcommands is the one that the modules registering commands import)."""

import sys

from . import main

sys.exit(main())
