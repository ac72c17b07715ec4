"""``workbench plant``: utilities of the field's physics."""

from __future__ import annotations

import argparse
import math

from workbench.cli.common import output_options, print_json, print_table
from workbench.errors import ConfigError
from workbench.physics.field import NOMINAL_FIELD
from workbench.physics.pump import ACUREX_PUMP
from workbench.signals import SIGNAL_TABLE
from workbench.physics.steady_state import steady_state_flow_l_s, steady_state_outlet_c
from workbench.sim.plant_spec import PLANT_PARAMETERS, PLANT_PRESETS, load_plant

__all__ = ["register"]


def cmd_steady_state(args: argparse.Namespace) -> int:
    pump = ACUREX_PUMP
    ranges = {"irradiance": (0.0, SIGNAL_TABLE["irradiance_w_m2"].high, "W/m²"),
              "t_in": (SIGNAL_TABLE["t_in_c"].low, SIGNAL_TABLE["t_in_c"].high, "°C"),
              "t_amb": (SIGNAL_TABLE["t_amb_c"].low, SIGNAL_TABLE["t_amb_c"].high, "°C"),
              "t_out": (SIGNAL_TABLE["t_out_c"].low, SIGNAL_TABLE["t_out_c"].high, "°C"),
              "flow_l_s": (pump.min_total_l_s, pump.max_total_l_s, "l/s (the pump's range)")}
    for name, (low, high, unit) in ranges.items():
        v = getattr(args, name)
        if v is not None and not (math.isfinite(v) and low <= v <= high):
            raise ConfigError(f"--{name.replace('_', '-')} must be in {low:g} to {high:g} {unit}, got {v}")
    params = NOMINAL_FIELD
    result: dict[str, float] = {"irradiance_w_m2": args.irradiance, "t_in_c": args.t_in, "t_amb_c": args.t_amb}
    if args.t_out is not None:
        result["t_out_c"] = args.t_out
        result["flow_total_l_s"] = steady_state_flow_l_s(params, args.irradiance, args.t_in, args.t_amb, args.t_out,
                                                         bracket_l_s=(pump.min_total_l_s, pump.max_total_l_s))
    else:
        result["flow_total_l_s"] = args.flow_l_s
        result["t_out_c"] = steady_state_outlet_c(params, args.irradiance, args.t_in, args.t_amb, args.flow_l_s)
    result["flow_per_loop_l_s"] = result["flow_total_l_s"] / params.n_loops
    if args.json:
        print_json(result)
    else:
        print_table(result)
    return 0


def cmd_show(args: argparse.Namespace) -> int:
    spec = load_plant(args.plant)
    data = spec.to_dict()
    # every parameter, the unset ones at their nominal value: a file ready to edit
    data["parameters"] = {name: data["parameters"].get(name, info.nominal) for name, info in PLANT_PARAMETERS.items()}
    if args.json:
        print_json(data)
    else:
        print(f"plant {spec.name}: inlet {spec.inlet}")
        for name, info in PLANT_PARAMETERS.items():
            value = data["parameters"][name]
            shown = value if not isinstance(value, dict) else " ".join(f"{k} {v[0]:g}, {v[1]:g}" for k, v in value.items())
            print(f"  {name:<34} {shown!s:<22} {info.meaning}")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``plant`` and its subcommands to the ``workbench`` parser."""
    p = sub.add_parser("plant", help="plant utilities", description="Utilities of the field's physics.")
    psub = p.add_subparsers(dest="plant_command", required=True, metavar="SUBCOMMAND")
    q = psub.add_parser(
        "steady-state", help="steady-state flow or outlet temperature of the field",
        description="Steady state of the field's equations (all loops open, nominal field): the total field "
        "flow for a given outlet temperature, or the outlet temperature for a given flow.",
    )
    q.add_argument("--irradiance", type=float, required=True, help="effective irradiance [W/m²], 0 to 1400")
    q.add_argument("--t-in", type=float, required=True, help="inlet temperature [°C]")
    q.add_argument("--t-amb", type=float, required=True, help="ambient temperature [°C]")
    g = q.add_mutually_exclusive_group(required=True)
    g.add_argument("--t-out", type=float, help="outlet temperature [°C]: solve for the flow")
    g.add_argument("--flow-l-s", type=float, help="total field flow [l/s], in the pump's 2 to 12 l/s: solve for "
                   "the outlet temperature")
    output_options(q, progress=False)
    q.set_defaults(func=cmd_steady_state)
    q = psub.add_parser(
        "show", help="print a plant description (a preset or a file)",
        description="Print a plant description: how the simulated field differs from the nominal one "
        "(docs/plants.md). With --json, the description as a file to edit and pass to --plant.",
    )
    q.add_argument("plant", nargs="?", default="realistic",
                   help=f"a preset ({', '.join(PLANT_PRESETS)}) or a plant .json file")
    output_options(q, progress=False)
    q.set_defaults(func=cmd_show)
