"""What every command shares: output options, JSON and table printing, progress bars."""

from __future__ import annotations

import argparse
import sys
from contextlib import contextmanager
from typing import Any, Iterator

from tqdm import tqdm

from workbench.progress import ProgressCallback
from workbench.io.figures import metric_unit
from workbench.io.strict_json import dumps

__all__ = ["HelpFormatter", "use_help_formatter", "output_options", "overwrite_option", "plant_option", "seed",
           "print_json", "print_table", "progress_bar"]


class HelpFormatter(argparse.ArgumentDefaultsHelpFormatter):
    """``--help`` with every option's default after its text (none where the default is
    unset, off or empty: the text says what happens then)."""

    def _get_help_string(self, action: argparse.Action) -> str | None:
        default = action.default
        if default is None or default is False or default is argparse.SUPPRESS or default == []:
            return action.help
        return super()._get_help_string(action)


def use_help_formatter(parser: argparse.ArgumentParser) -> None:
    """Give ``parser`` and all its sub-commands (at any depth) the :class:`HelpFormatter`."""
    parser.formatter_class = HelpFormatter
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for sub in action.choices.values():
                use_help_formatter(sub)


def output_options(p: argparse.ArgumentParser, progress: bool = True) -> None:
    """``--json`` on every reporting command, and ``--no-progress`` on the long ones."""
    if progress:
        p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--json", action="store_true", help="machine-readable output")


def plant_option(p: argparse.ArgumentParser) -> None:
    """``--plant``: the simulated field, a preset or a plant description file."""
    p.add_argument("--plant", default="nominal",
                   help="simulated plant: 'nominal' (the field as designed), 'realistic' (the spreads of fields in "
                        "service) or a plant .json file (docs/plants.md; `workbench plant show` prints a preset); "
                        "each run draws its plant from its seed")


def seed(text: str) -> int:
    """An argparse type: a seed, an integer from 0 to 2**63 − 1."""
    try:
        value = int(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"must be a whole number from 0 to 2**63 - 1, got {text!r}") from exc
    if not 0 <= value < 2**63:
        raise argparse.ArgumentTypeError(f"must be a whole number from 0 to 2**63 - 1, got {text!r}")
    return value


def overwrite_option(p: argparse.ArgumentParser) -> None:
    """``--overwrite`` on every command that writes: replace a previous output (never
    anything else)."""
    p.add_argument("--overwrite", action="store_true",
                   help="replace an existing output file, or a previous output of another workbench command")


def print_json(obj: Any) -> None:
    """Strict JSON on stdout: non-finite numbers become null."""
    print(dumps(obj, indent=2))


def print_table(rows: dict[str, Any], unit: str | None = None, units: dict[str, str] | None = None) -> None:
    """``key  value unit`` lines, numbers to four significant digits; a number's unit is
    ``units[key]``, else ``unit`` when given, else the one the key's suffix names
    (``iae_c_h`` → °C·h)."""
    width = max(len(k) for k in rows)
    for k, v in rows.items():
        if isinstance(v, float):
            u = (units or {}).get(k, unit if unit is not None else metric_unit(k))
            text = "n/a" if v != v else f"{v:.4g} {u}"
            print(f"  {k:<{width}}  {text}".rstrip())
        else:
            print(f"  {k:<{width}}  {v}")


@contextmanager
def progress_bar(enabled: bool, desc: str, unit: str) -> Iterator[ProgressCallback | None]:
    """A tqdm bar with ETA on stderr fed by a ``progress(done, total)`` callback, or None
    when disabled or when stderr is not a terminal (a log file gets no bar)."""
    if not enabled or not sys.stderr.isatty():
        yield None
        return
    bar = tqdm(desc=desc, unit=unit, leave=False, file=sys.stderr)

    def update(done: int, total: int) -> None:
        bar.total = total
        bar.n = done
        bar.refresh()

    try:
        yield update
    finally:
        bar.close()
