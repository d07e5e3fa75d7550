"""``python -m jumpopt`` runs the command line."""

from .cli import command

command()
