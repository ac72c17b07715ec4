"""Controllers by name, as scenarios and the CLI refer to them."""

from __future__ import annotations

from pathlib import Path
from dataclasses import fields
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from workbench.control.mpc import MPCConfig

from workbench.control.base import Controller
from workbench.control.baselines import PIFeedforward, PIFeedforwardConfig

CONTROLLER_NAMES = ("pi-ff", "nmpc-fixed", "nmpc", "nmpc-oc")

#: Initial weight covariance of the adaptive controllers. The paper's Pww(0) (5e-3 in 5.1,
#: 2e-3 in 5.2) refers to its own signal scaling; on the workbench's (zero mean, unit
#: variance) the closed loop then degrades badly. Measured on paper-5.2 with nmpc-oc
#: (seed 0) on checkpoints/acurex-physics.pt: Pww(0) = 2e-3 → outlet up to 358 °C; 1e-4 →
#: IAE 43.2 °C·h, 330 °C; 1e-5 → 19.6; 1e-6 → 18.4 (pi-ff: 17.8); on the default model
#: (acurex-physics-warm.pt): 1e-5 → 18.7, 1e-6 → 17.1, 1e-7 → 16.9. The controllers default
#: to 1e-6 and keep the paper's μ and Pxx(0); ``--pww 5e-3`` restores the paper's number.
DEFAULT_P_WW0 = 1e-6


def make_controller(name: str, sample_time_s: float = 15.0, checkpoint: str | Path | None = None,
                    mpc: "MPCConfig | None" = None, **filter_overrides: float) -> Controller:
    """A fresh controller of the given name.

    ``pi-ff`` is the classic baseline; ``nmpc-fixed`` the neural MPC on the offline model;
    ``nmpc`` adds dual-UKF adaptation with the paper's experiment 5.1 filter settings;
    ``nmpc-oc`` adds the offset compensator with the settings of experiment 5.2.
    ``mpc`` replaces the MPC settings (horizons, weights, bounds); ``filter_overrides``
    (``p_ww0``, ``mu``, ...) change the dual-UKF preset (see :data:`DEFAULT_P_WW0`).
    """
    if name == "pi-ff":
        return PIFeedforward(PIFeedforwardConfig(sample_time_s=sample_time_s))
    if name in ("nmpc-fixed", "nmpc", "nmpc-oc"):
        from workbench.control.mpc import MPCConfig
        from workbench.control.nmpc import NeuralMPC, NeuralMPCConfig
        from workbench.estimation.dual_ukf import preset

        overrides = {"p_ww0": DEFAULT_P_WW0, **filter_overrides}
        filter_config = preset("paper-5.2" if name == "nmpc-oc" else "paper-5.1", **overrides)
        config = NeuralMPCConfig(adapt=name != "nmpc-fixed", offset=name == "nmpc-oc", filter=filter_config,
                                 mpc=mpc or MPCConfig())
        return NeuralMPC(checkpoint, config, name=name + ("+preview" if config.mpc.reference_preview else ""))
    raise ValueError(f"unknown controller {name!r}; available: {list(CONTROLLER_NAMES)}")


def controller_from_options(name: str, options: dict[str, Any], sample_time_s: float = 15.0,
                            where: str = "options") -> Controller:
    """A fresh controller from flat settings, as campaign specs give them.

    For ``pi-ff``: fields of :class:`PIFeedforwardConfig`. For the neural MPCs:
    ``checkpoint``, ``mpc.<field>`` (:class:`~workbench.control.mpc.MPCConfig`) and fields
    of the dual-UKF configuration (``p_ww0``, ``mu``, ...). Unknown names are errors that
    name ``where``.
    """
    options = dict(options)
    if name == "pi-ff":
        known = {f.name for f in fields(PIFeedforwardConfig)} - {"feedforward", "sample_time_s"}
        if set(options) - known:
            raise ValueError(f"{where}: unknown pi-ff setting(s) {sorted(set(options) - known)}; "
                             f"known: {sorted(known)}")
        ctrl: Controller = PIFeedforward(PIFeedforwardConfig(sample_time_s=sample_time_s, **options))
        return ctrl
    from workbench.control.mpc import MPCConfig
    from workbench.estimation.dual_ukf import DualUKFConfig

    checkpoint = options.pop("checkpoint", None)
    mpc_fields = {k.split(".", 1)[1]: options.pop(k) for k in list(options) if k.startswith("mpc.")}
    mknown = {f.name for f in fields(MPCConfig)}
    if set(mpc_fields) - mknown:
        raise ValueError(f"{where}: unknown MPC setting(s) "
                         f"{sorted('mpc.' + k for k in set(mpc_fields) - mknown)}; known: mpc.{sorted(mknown)}")
    fknown = {f.name for f in fields(DualUKFConfig)}
    if set(options) - fknown:
        raise ValueError(f"{where}: unknown setting(s) {sorted(set(options) - fknown)}; "
                         f"known: checkpoint, mpc.<field>, {sorted(fknown)}")
    mpc = MPCConfig(**mpc_fields) if mpc_fields else None
    return make_controller(name, sample_time_s, checkpoint=checkpoint, mpc=mpc, **options)
