"""The workbench's exceptions: what a user can fix, told apart from bugs.

Validation raises one of these; the command line maps exactly these (and a missing file)
to a one-line message and exit code 2. Any other exception is a bug: it keeps its
traceback and exit code 1.

Each subclasses the built-in exception a Python caller would expect (``ValueError`` for
bad settings and data, ``FloatingPointError`` for a divergence), so ``except ValueError``
still catches them.

Examples
--------
>>> from workbench.errors import ConfigError, WorkbenchError
>>> try:
...     raise ConfigError("PumpConfig.max_total_l_s must be finite and > 0, got nan")
... except ValueError as exc:
...     print(isinstance(exc, WorkbenchError), exc)
True PumpConfig.max_total_l_s must be finite and > 0, got nan
"""

from __future__ import annotations

__all__ = ["WorkbenchError", "ConfigError", "DataError", "DivergenceError"]


class WorkbenchError(Exception):
    """Base of the errors a user can fix (bad settings, bad data, a diverged run)."""


class ConfigError(WorkbenchError, ValueError):
    """A setting is invalid: an option, a configuration field, a spec or scenario key."""


class DataError(WorkbenchError, ValueError):
    """Data read from a file or given as arrays is unusable (missing columns, non-finite
    values, a time axis that does not increase, a malformed file)."""


class DivergenceError(WorkbenchError, FloatingPointError):
    """A simulation, a filter or a training run produced non-finite numbers."""
