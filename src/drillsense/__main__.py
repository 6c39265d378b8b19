"""``python -m drillsense``: the command line."""

from .cli import main

main()
