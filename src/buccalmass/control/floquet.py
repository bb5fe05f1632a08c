"""The closed-loop feeding cycle as a hybrid dynamical system: the public API.

Shooting on the section of I2's drive onset, Floquet multipliers from the monodromy matrix with
a saltation matrix at every event, the infinitesimal phase response curve, the response of the
period, the event times and the shape to a load, continuation of the cycle (docs/cycles.md).
One job per module:

* :mod:`buccalmass.control.mode_field`: the vector field of one mode, its Jacobian and the
  switching functions (compiled);
* :mod:`buccalmass.control.variational`: the variational equations and the adjoint, integrated
  by the engine's step loop (compiled);
* :mod:`buccalmass.control.hybrid`: modes, events, the controller's update, saltation matrices;
* :mod:`buccalmass.control.orbit`: the return map, shooting, the monodromy matrix;
* :mod:`buccalmass.control.responses`: lTRC, iPRC, iSRC, durations, behaviour, the report;
* :mod:`buccalmass.control.cycle_branch`: pseudo-arclength continuation of the cycle.

``python -m buccalmass.control.floquet [CONTROLLER ...]`` prints the loaded-swallow comparison
with Gill & Chiel 2020 (docs/cycles.md).
"""

from __future__ import annotations

from .cycle_branch import continue_cycle
from .hybrid import STATE_NAMES, STATE_UNITS, HybridLoop
from .orbit import Cycle, engine_transient, periodic_orbit, return_map
from .responses import (
    GILL_CHIEL_2020,
    behaviour,
    cycle_report,
    durations,
    loaded_swallow_response,
    orbit_samples,
    period_sensitivity,
    phase_response,
    shape_response,
)

__all__ = ["HybridLoop", "Cycle", "periodic_orbit", "return_map", "engine_transient", "cycle_report", "continue_cycle", "behaviour",
           "durations", "orbit_samples", "period_sensitivity", "phase_response", "shape_response", "loaded_swallow_response",
           "GILL_CHIEL_2020", "STATE_NAMES", "STATE_UNITS"]


def _main() -> None:  # pragma: no cover - the numbers of docs/cycles.md
    import json
    import sys

    controllers = sys.argv[1:] or ["reduced-swallow", "boolean-swallow"]
    print(json.dumps([loaded_swallow_response(c) for c in controllers], indent=1))


if __name__ == "__main__":  # pragma: no cover
    _main()
