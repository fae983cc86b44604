"""``python -m syncobs`` runs the ``syncobs`` command."""

import sys

from .cli import main

sys.exit(main())
