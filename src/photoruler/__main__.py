"""``python -m photoruler`` runs the command-line interface."""

from .cli import main

main()
