"""Every controller by name: one dict of factories, used by the command line, campaigns,
fault sets and benchmarks alike.

A factory takes flat settings (as options and campaign specs give them) and the
:class:`ControllerContext` of the loop it is built for, and returns a fresh controller:

* ``pi-ff`` — the classic PI + feedforward baseline; settings: fields of
  :class:`~workbench.control.baselines.PIFeedforwardConfig`;
* ``nmpc-fixed``, ``nmpc``, ``nmpc-oc`` — the neural MPC on the offline model, with dual-UKF
  adaptation (the paper's experiment 5.1 filter; ``nmpc`` estimates the optical efficiency
  factor by default, :data:`DEFAULT_ADAPTED`), and with the offset compensator too
  (experiment 5.2, adapting the weights); ``nmpc-fixed-oc`` — the offline model with the
  offset compensator and no adaptation (nmpc-oc without its weight filter: what adaptation
  adds to it); settings:
  ``checkpoint`` (a file; default the shipped control model),
  ``mpc`` (a preset of :data:`~workbench.control.mpc.MPC_PRESETS`: ``tuned``, the default,
  or ``paper``), ``mpc.<field>`` (:class:`~workbench.control.mpc.MPCConfig`, over the
  preset), ``reset_keep`` and ``optics_hold_*``
  (:class:`~workbench.control.nmpc.NeuralMPCConfig`) and the dual-UKF fields (``adapted``,
  ``p_ww0``, ``mu``, ...);
* ``oracle``, ``oracle-no-forecast`` — the exact-model bound with and without the day's
  disturbance forecast; settings: fields of
  :class:`~workbench.control.exact_model_bound.ExactModelBoundConfig`; it needs the
  simulated plant and the day's disturbances in the context;
* ``mpc-exact-plant`` — the neural controllers' MPC on the exact plant's predictions
  (:class:`~workbench.control.exact_plant_mpc.ExactPlantMPC`), a bound for the decomposition
  of the gap; settings: ``mpc`` and ``mpc.<field>`` as the neural MPCs', ``forecast``,
  ``delta_l_s`` and ``passes``; it needs the same context as the oracle.

Examples
--------
>>> sorted(CONTROLLERS)
['mpc-exact-plant', 'nmpc', 'nmpc-fixed', 'nmpc-fixed-oc', 'nmpc-oc', 'oracle', 'oracle-no-forecast', 'pi-ff']
>>> make_controller("pi-ff", {"kp": 0.8}).config.kp
0.8
>>> make_controller("nmpc-oc", {"mpc": "paper"}).config.mpc.horizon_p
10
>>> f = make_controller("nmpc").config.filter
>>> f.adapted, f.p_ww0
('optics', 0.0001)
>>> f = make_controller("nmpc", {"adapted": "all"}).config.filter
>>> f.adapted, f.p_ww0
('all', 1e-06)
>>> make_controller("pi-ff", {"gain": 1.0})
Traceback (most recent call last):
...
workbench.errors.ConfigError: options: unknown setting 'gain'; known: ['flow_max_l_s', ...]
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable, Mapping

from workbench.control.baselines import PIFeedforward, PIFeedforwardConfig
from workbench.control.exact_model_bound import ExactModelBound, ExactModelBoundConfig
from workbench.control.exact_plant_mpc import ExactPlantMPC
from workbench.control.mpc import DEFAULT_MPC_PRESET, MPCConfig, mpc_preset
from workbench.control.nmpc import NeuralMPC, NeuralMPCConfig
from workbench.control.offset import OffsetConfig
from workbench.errors import ConfigError
from workbench.estimation.dual_ukf import DualUKFConfig, preset
from workbench.loop import Controller
from workbench.physics.field import FieldParameters
from workbench.physics.pump import ACUREX_PUMP, PumpConfig
from workbench.resources import DEFAULT_CONTROL_MODEL, shipped_checkpoint
from workbench.signals import DisturbanceProfile
from workbench.validation import config_from_settings, split_settings

__all__ = ["ControllerContext", "ControllerFactory", "CONTROLLERS", "CONTROLLER_NAMES", "EXACT_MODEL_BOUNDS",
           "DEFAULT_P_WW0", "DEFAULT_P_OPTICS0", "DEFAULT_ADAPTED", "OFFSET_COMPENSATED", "NON_ADAPTIVE",
           "make_controller"]

#: Initial weight covariance Pww(0) of the adaptive controllers. The paper's values (5e-3 in
#: 5.1, 2e-3 in 5.2) refer to its own signal scaling; on the workbench's (zero mean, unit
#: variance) they make the closed loop diverge. 1e-6 is the value that keeps the faulted day's
#: error within its target; 1e-5 adapts faster to a drifted plant but learns more of a sensor
#: fault before it is isolated (docs/control.md). The paper's μ and Pxx(0) are kept.
DEFAULT_P_WW0 = 1e-6
#: Initial variance Pww(0) of the optical factor η (``adapted = "optics"``) [-²]: η's
#: standard deviation 0.01, capped there by the forgetting. It tracks a 10 % optical loss in
#: 13 min; 3e-4 does in 8 min but overshoots 305 °C on a cloudy day (docs/control.md).
DEFAULT_P_OPTICS0 = 1e-4
#: What each adaptive neural MPC estimates by default (``DualUKFConfig.adapted``): ``nmpc``
#: the optical efficiency factor η, a physical parameter of the field; ``nmpc-oc`` the
#: model's weights, as the paper's dual UKF (its offset compensator removes the offset η
#: would). docs/control.md has the measurements.
DEFAULT_ADAPTED: dict[str, str] = {"nmpc": "optics", "nmpc-oc": "all", "nmpc-fixed": "all", "nmpc-fixed-oc": "all"}

#: The neural MPCs that run the offset compensator (eq. 6), and those that do not adapt.
OFFSET_COMPENSATED = ("nmpc-oc", "nmpc-fixed-oc")
NON_ADAPTIVE = ("nmpc-fixed", "nmpc-fixed-oc")


@dataclass(frozen=True)
class ControllerContext:
    """What a factory may know of the loop a controller is built for.

    Attributes
    ----------
    sample_time_s : float
        Ts [s].
    plant : FieldParameters or None
        The simulated plant's parameters: for the exact-model bound only, which is a bound
        because it knows them.
    pump : PumpConfig
        The pump's limits.
    disturbances : DisturbanceProfile or None
        The day's true disturbances at every sample: for the exact-model bound only.
    initial_reference_c : float or None
        The first set point [°C]: for the exact-model bound only.
    """

    sample_time_s: float = 15.0
    plant: FieldParameters | None = None
    pump: PumpConfig = ACUREX_PUMP
    disturbances: DisturbanceProfile | None = None
    initial_reference_c: float | None = None


#: ``factory(settings, context, where) -> Controller``; ``where`` names the settings in errors.
ControllerFactory = Callable[[Mapping[str, Any], ControllerContext, str], Controller]


def _pi_ff(settings: Mapping[str, Any], context: ControllerContext, where: str) -> Controller:
    base = PIFeedforwardConfig(sample_time_s=context.sample_time_s)
    return PIFeedforward(config_from_settings(PIFeedforwardConfig, settings, where, base=base,
                                              exclude=("feedforward", "sample_time_s")))


def _neural_mpc(name: str) -> ControllerFactory:
    def factory(settings: Mapping[str, Any], context: ControllerContext, where: str) -> Controller:
        rest = dict(settings)
        checkpoint = rest.pop("checkpoint", None)
        reset_keep = rest.pop("reset_keep", NeuralMPCConfig.reset_keep)
        hold = {k: rest.pop(k) for k in ("optics_hold_window_samples", "optics_hold_range_c") if k in rest}
        preset_name = rest.pop("mpc", DEFAULT_MPC_PRESET)
        if not isinstance(preset_name, str):
            raise ConfigError(f"{where}: mpc must be a preset name ('tuned', 'paper'); the settings go as "
                              f"mpc.<field>, got mpc = {preset_name!r}")
        mpc_settings, rest = split_settings(rest, "mpc")
        mpc = config_from_settings(MPCConfig, mpc_settings, f"{where} (MPC settings mpc.*)",
                                   base=_mpc_preset(preset_name, where))
        offset_settings, rest = split_settings(rest, "offset")
        compensated = name in OFFSET_COMPENSATED
        if offset_settings and not compensated:
            raise ConfigError(f"{where}: offset.* settings apply to {' and '.join(OFFSET_COMPENSATED)} only (the "
                              f"controllers with the offset compensator), got "
                              f"{sorted('offset.' + k for k in offset_settings)} for {name}")
        offset = config_from_settings(OffsetConfig, offset_settings, f"{where} (offset compensator settings offset.*)")
        adapted = rest.get("adapted", DEFAULT_ADAPTED[name])
        base = preset("paper-5.2" if compensated else "paper-5.1", adapted=adapted,
                      p_ww0=DEFAULT_P_OPTICS0 if adapted == "optics" else DEFAULT_P_WW0)
        if set(rest) - set(DualUKFConfig.__dataclass_fields__):
            known = ["checkpoint", "mpc", "mpc.<field>", "offset.<field>", "optics_hold_range_c",
                     "optics_hold_window_samples", "reset_keep",
                     *sorted(DualUKFConfig.__dataclass_fields__)]
            raise ConfigError(f"{where}: unknown setting(s) {sorted(set(rest) - set(DualUKFConfig.__dataclass_fields__))}; "
                              f"known: {known}")
        filter_config = config_from_settings(DualUKFConfig, rest, where, base=base)
        try:
            config = NeuralMPCConfig(adapt=name not in NON_ADAPTIVE, offset=compensated, filter=filter_config,
                                     mpc=mpc, offset_config=offset, reset_keep=reset_keep, **hold)
        except ConfigError as exc:
            raise ConfigError(f"{where}: {exc}") from None
        path = checkpoint if checkpoint is not None else shipped_checkpoint(DEFAULT_CONTROL_MODEL)
        label = name if preset_name == DEFAULT_MPC_PRESET else f"{name}+{preset_name}"
        return NeuralMPC.from_checkpoint(path, config, name=label)

    return factory


def _mpc_preset(name: str, where: str) -> MPCConfig:
    try:
        return mpc_preset(name)
    except ConfigError as exc:
        raise ConfigError(f"{where}: {exc}") from None


def _require_world(context: ControllerContext) -> None:
    if context.plant is None or context.disturbances is None or context.initial_reference_c is None:
        raise ConfigError("the exact-model bounds (oracle, mpc-exact-plant) need the simulated plant, the day's "
                          "disturbances and the first set point: they can only run on a fault-free simulated scenario")


def _exact_model_bound(forecast: bool) -> ControllerFactory:
    def factory(settings: Mapping[str, Any], context: ControllerContext, where: str) -> Controller:
        config = config_from_settings(ExactModelBoundConfig, {**settings, "forecast": forecast}, where)
        _require_world(context)
        return ExactModelBound(context.plant, context.pump, context.disturbances, context.initial_reference_c,
                               context.sample_time_s, config)

    return factory


def _exact_plant_mpc(settings: Mapping[str, Any], context: ControllerContext, where: str) -> Controller:
    rest = dict(settings)
    preset_name = rest.pop("mpc", DEFAULT_MPC_PRESET)
    forecast, delta, passes = rest.pop("forecast", False), rest.pop("delta_l_s", 0.02), rest.pop("passes", 1)
    mpc_settings, rest = split_settings(rest, "mpc")
    if rest:
        raise ConfigError(f"{where}: unknown setting(s) {sorted(rest)}; known: ['delta_l_s', 'forecast', 'mpc', 'mpc.<field>', 'passes']")
    if not isinstance(forecast, bool):
        raise ConfigError(f"{where}: forecast must be true or false, got {forecast!r}")
    mpc = config_from_settings(MPCConfig, mpc_settings, f"{where} (MPC settings mpc.*)", base=_mpc_preset(preset_name, where))
    _require_world(context)
    return ExactPlantMPC(context.plant, context.pump, context.disturbances, context.initial_reference_c,
                         context.sample_time_s, mpc, forecast=forecast, delta_l_s=delta, passes=passes)


#: The controllers by name.
CONTROLLERS: dict[str, ControllerFactory] = {
    "pi-ff": _pi_ff,
    "nmpc-fixed": _neural_mpc("nmpc-fixed"),
    "nmpc": _neural_mpc("nmpc"),
    "nmpc-oc": _neural_mpc("nmpc-oc"),
    "nmpc-fixed-oc": _neural_mpc("nmpc-fixed-oc"),
    "oracle": _exact_model_bound(forecast=True),
    "oracle-no-forecast": _exact_model_bound(forecast=False),
    "mpc-exact-plant": _exact_plant_mpc,
}
CONTROLLER_NAMES = tuple(CONTROLLERS)
#: The names that are performance bounds rather than controllers a field could run.
EXACT_MODEL_BOUNDS = ("oracle", "oracle-no-forecast", "mpc-exact-plant")


def make_controller(name: str, settings: Mapping[str, Any] | None = None, context: ControllerContext | None = None,
                    where: str = "options") -> Controller:
    """A fresh controller of the given name, with flat ``settings`` (see the module docstring).

    Raises
    ------
    ConfigError
        An unknown name (the message lists every name) or setting.
    """
    if name not in CONTROLLERS:
        raise ConfigError(f"unknown controller {name!r}; available: {list(CONTROLLER_NAMES)}")
    return CONTROLLERS[name](dict(settings or {}), context or ControllerContext(), where)
