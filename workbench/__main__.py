"""``python -m workbench``: the command line."""

from workbench.cli import console_main

console_main()
