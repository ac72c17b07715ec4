"""Collection settings of the whole project: the package's docstring examples run as doctests."""

collect_ignore = ["workbench/__main__.py"]
