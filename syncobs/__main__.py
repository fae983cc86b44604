"""``python -m syncobs`` runs the ``syncobs`` command."""

from .cli import console

console()
