"""Data shipped inside the package: the trained checkpoints and the built-in campaign specs.

Found through :mod:`importlib.resources`, so they are there however the package was
installed (from a checkout, editable, or as a wheel).

Examples
--------
>>> shipped_checkpoint(DEFAULT_CONTROL_MODEL).name
'acurex-physics-warm.pt'
>>> "mc-robustness" in builtin_campaigns()
True
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

from workbench.errors import ConfigError

__all__ = ["DEFAULT_CONTROL_MODEL", "DEFAULT_RESIDUAL_MODEL", "shipped_checkpoint", "shipped_checkpoints",
           "builtin_campaigns", "builtin_campaign"]

#: Model of the neural MPC controllers unless another is given: measured disturbances and the
#: irradiance/flow feature as inputs, trained after a linear warm-up (checkpoints/README.md
#: tells how each shipped model was trained).
DEFAULT_CONTROL_MODEL = "acurex-physics-warm.pt"
#: Model of the diagnosis' innovation residual. The shipped fault sets' residuals, and so the
#: classifiers trained on them, come from it: another one needs the fault sets made again and
#: the classifiers retrained.
DEFAULT_RESIDUAL_MODEL = "acurex-physics.pt"


def _root() -> Path:
    return Path(str(resources.files(__name__)))


def shipped_checkpoints() -> list[str]:
    """File names of the shipped checkpoints."""
    return sorted(p.name for p in (_root() / "checkpoints").glob("*.pt"))


def shipped_checkpoint(name: str) -> Path:
    """Path of a shipped checkpoint by file name.

    Raises
    ------
    ConfigError
        No shipped checkpoint of that name (the message lists them).
    """
    path = _root() / "checkpoints" / name
    if not path.is_file():
        raise ConfigError(f"no shipped checkpoint {name!r}; shipped: {shipped_checkpoints()}")
    return path


def builtin_campaigns() -> dict[str, Path]:
    """Built-in campaign specs: name → TOML file."""
    return {p.stem: p for p in sorted((_root() / "campaigns").glob("*.toml"))}


def builtin_campaign(name: str) -> Path | None:
    """The TOML file of a built-in campaign spec, or None."""
    return builtin_campaigns().get(name)
