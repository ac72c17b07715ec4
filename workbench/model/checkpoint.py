"""Model checkpoints: one file with everything needed to use a trained model.

Contents: format tag and version, the model configuration, the weights θ, the input/output
scaling, the input and output names and units, the sample time, the hash of the data it was
trained on (and that data's manifest, when there is one), training summary, and the package
version. Written atomically (temporary file, then rename); loading validates every part
and names what is wrong.

Examples
--------
>>> import tempfile, pathlib
>>> from workbench.model.nssnn import NSSNN, NSSNNConfig
>>> ckpt = Checkpoint(NSSNN(NSSNNConfig(n_inputs=1)), ["flow_cmd_l_s"], ["t_out_c"], 15.0)
>>> path = save_checkpoint(ckpt, pathlib.Path(tempfile.mkdtemp()) / "m.pt")
>>> load_checkpoint(path).outputs, guess_unit("t_out_c")
(['t_out_c'], '°C')
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import torch

from workbench._version import __version__
from workbench.errors import ConfigError, DataError
from workbench.io.torchfile import load_payload, save_payload
from workbench.model.data import parse_column_spec
from workbench.model.nssnn import NSSNN, NSSNNConfig
from workbench.signals import unit_from_name

__all__ = [
    "FORMAT", "FORMAT_VERSION", "REQUIRED", "guess_unit", "Checkpoint", "save_checkpoint", "load_checkpoint"
]

FORMAT = "workbench-nssnn"
FORMAT_VERSION = 1
REQUIRED = ("format", "format_version", "model_config", "theta", "scaling", "inputs", "outputs", "sample_time_s")


def guess_unit(name: str) -> str:
    """Unit from the naming convention of the workbench's columns (``t_out_c`` → °C)."""
    return unit_from_name(name)


@dataclass
class Checkpoint:
    """A trained model with its metadata.

    Attributes
    ----------
    model : NSSNN
    inputs, outputs : list of str
        Column specs the model was trained on (``name`` or ``name=expression``), in order.
    units : dict
        Column name → unit.
    sample_time_s : float
    data_hash : str
        SHA-256 of the training files.
    info : dict
        Anything else (training summary, data manifest, validation metrics).
    """

    model: NSSNN
    inputs: list[str]
    outputs: list[str]
    sample_time_s: float
    units: dict[str, str] = field(default_factory=dict)
    data_hash: str = ""
    info: dict[str, Any] = field(default_factory=dict)


def save_checkpoint(ckpt: Checkpoint, path: str | Path) -> Path:
    """Write the checkpoint to ``path`` atomically."""
    m = ckpt.model
    payload = {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "workbench_version": __version__,
        "model_config": m.config.to_dict(),
        "theta": m.theta.detach().to(torch.float64).clone(),
        "scaling": {k: getattr(m, k).detach().to(torch.float64).clone() for k in ("u_mean", "u_std", "y_mean", "y_std")},
        "inputs": list(ckpt.inputs),
        "outputs": list(ckpt.outputs),
        "units": dict(ckpt.units),
        "sample_time_s": float(ckpt.sample_time_s),
        "data_hash": ckpt.data_hash,
        "info": ckpt.info,
    }
    return save_payload(payload, path)


def load_checkpoint(path: str | Path, expect_config: NSSNNConfig | None = None) -> Checkpoint:
    """Read and validate a checkpoint.

    Raises
    ------
    DataError
        Not a checkpoint file (corrupt, truncated, another format), a missing part, weights
        of another shape than the configuration, non-finite values, a stored column
        expression outside the expression language, or a configuration other than
        ``expect_config``.
    """
    path = Path(path)
    payload = load_payload(path, FORMAT, "checkpoint")
    missing = [k for k in REQUIRED if k not in payload]
    if missing:
        raise DataError(f"{path}: checkpoint lacks {missing}")
    if payload["format_version"] != FORMAT_VERSION:
        raise DataError(f"{path}: checkpoint format version {payload['format_version']} (this workbench reads {FORMAT_VERSION})")
    try:
        config = NSSNNConfig(**payload["model_config"])
    except (TypeError, ValueError) as exc:
        raise DataError(f"{path}: bad model_config {payload['model_config']!r}: {exc}") from exc
    if expect_config is not None and config != expect_config:
        raise DataError(f"{path}: checkpoint model is {config}, expected {expect_config}")
    theta = payload["theta"]
    if not isinstance(theta, torch.Tensor) or theta.shape != (config.n_weights,):
        shape = tuple(theta.shape) if isinstance(theta, torch.Tensor) else type(theta).__name__
        raise DataError(f"{path}: theta has shape {shape}, the configuration needs ({config.n_weights},)")
    if not torch.isfinite(theta).all():
        raise DataError(f"{path}: theta holds non-finite values")
    inputs, outputs = list(payload["inputs"]), list(payload["outputs"])
    for spec in (*inputs, *outputs):
        if not isinstance(spec, str):
            raise DataError(f"{path}: column specs must be strings, got {spec!r}")
        try:  # a stored expression is checked against the language before anything runs
            parse_column_spec(spec)
        except ConfigError as exc:
            raise DataError(f"{path}: stored column spec {spec!r} is not allowed: {exc}") from exc
    if len(inputs) != config.n_inputs or len(outputs) != config.n_outputs:
        raise DataError(
            f"{path}: {len(inputs)} input and {len(outputs)} output names for a model of "
            f"{config.n_inputs} inputs and {config.n_outputs} outputs"
        )
    ts = float(payload["sample_time_s"])
    if not (math.isfinite(ts) and ts > 0):
        raise DataError(f"{path}: sample_time_s must be positive, got {ts}")
    model = NSSNN(config, dtype=torch.float64, seed=None)
    model.load_flat_weights(theta)
    s = payload["scaling"]
    model.set_scaling(s["u_mean"], s["u_std"], s["y_mean"], s["y_std"])
    return Checkpoint(
        model=model, inputs=inputs, outputs=outputs, sample_time_s=ts, units=dict(payload.get("units", {})),
        data_hash=str(payload.get("data_hash", "")), info=dict(payload.get("info", {})),
    )
