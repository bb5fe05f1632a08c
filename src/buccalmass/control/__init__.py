"""Closed-loop control of the buccal mass: controllers as data, loads, compiled event-driven runs.

* :mod:`.spec` - controllers and loads as data (TOML or dataclasses), compiled to arrays;
* :mod:`.logic` - the compiled controller update (comparators, Boolean neurons, motor map);
* :mod:`.loads` - the load laws (prescribed ramp, tethered seaweed with friction);
* :mod:`.kernel` - the compiled Dormand-Prince integrator with located state events, batched;
* :mod:`.reference` - the SciPy ``solve_ivp``-with-events reference path;
* :mod:`.cycles` - cycle periods, peaks and I1/I3's role per cycle.

See docs/control.md.
"""

from .run import event_table, replay_stimulus, simulate_closed_loop
from .spec import ClosedLoop, Comparator, Controller, Load, SensoryInput, builtin_controllers, builtin_loads, compile_controller, load_controller, load_load
from ..solve import register_online_input
from .run import simulate_input as _simulate_input

register_online_input(Controller, _simulate_input)
register_online_input(ClosedLoop, _simulate_input)

__all__ = [
    "simulate_closed_loop",
    "event_table",
    "replay_stimulus",
    "Controller",
    "ClosedLoop",
    "Comparator",
    "SensoryInput",
    "Load",
    "compile_controller",
    "load_controller",
    "load_load",
    "builtin_controllers",
    "builtin_loads",
]
