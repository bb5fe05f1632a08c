"""The one output schema: every variable a run can return, with its unit and description.

Every Dataset :func:`buccalmass.solve.simulate` returns, for one member or ten
thousand, and every CSV :func:`buccalmass.io.write_run` writes, is built from the
tables here (:data:`TIME_COURSES`, :data:`SUMMARY`) by :func:`build_dataset`:

* time courses over ``time`` [s] (and ``member`` for a batch), in this order,
  which is also the order of the CSV columns after ``time_s``;
* summary variables, one value per member (0-d for a single run): the outcome
  (``status``, ``message``), the summary of :mod:`buccalmass.summary`, the final
  state (``final_*``: where the run ends, from which its end equilibrium is found), the work
  done (``steps``, ``rhs_evaluations``) and the self-checks of :mod:`buccalmass.checks`;
* a closed-loop run (a controller as the input, :mod:`buccalmass.control`) has every one of
  these and the closed loop's own: the time courses of :data:`LOOP_COURSES`, the summary of
  :data:`LOOP_SUMMARY` and the event log :data:`EVENT_LOG` over ``event`` (member x event),
  with the controller's neurons as the coordinate ``neuron``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping, TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # annotations only: xarray is imported where a Dataset is built
    import xarray as xr

__all__ = ["Variable", "TIME_COURSES", "SUMMARY", "LOOP_COURSES", "LOOP_SUMMARY", "EVENT_LOG", "VARIABLES", "UNITS", "build_arrays",
           "build_dataset", "MEMBER", "EVENT"]

#: Name of the batch dimension.
MEMBER = "member"
#: Name of the event log's dimension (closed loop).
EVENT = "event"


@dataclass(frozen=True)
class Variable:
    """One output variable: name, unit (``"1"`` dimensionless, ``""`` for text) and description."""

    name: str
    unit: str
    description: str


TIME_COURSES: tuple[Variable, ...] = (
    Variable("x_m", "m", "sphere centre relative to the I1/I3 ring plane, anterior positive"),
    Variable("x_bml", "BML", "displacement from rest in buccal-mass lengths, anterior positive"),
    Variable("y_m", "m", "I1/I3 torus major radius"),
    Variable("r_m", "m", "I1/I3 torus tube radius"),
    Variable("act_i2", "1", "I2 activation Act (eq 6c)"),
    Variable("act_i1i3", "1", "I1/I3 activation Act (eq 6c)"),
    Variable("f_i2_n", "N", "axial force of I2 on the sphere (direct, eq 11a, and through the ring, eq 11b)"),
    Variable("f_i1i3_n", "N", "axial force of I1/I3 on the sphere through the ring (eq 11b, F2 tan theta)"),
    Variable("f_hinge_n", "N", "axial force of the hinge on the sphere"),
    Variable("v_m_s", "m/s", "sphere velocity, anterior positive"),
    Variable("f_i1i3_active_n", "N", "active part of I1/I3's axial force on the sphere (Act LT FV of eq 5, no passive tension)"),
    Variable("maxwell_force_n", "N", "force in the hinge's Maxwell element"),
    Variable("i2_length_ratio", "1", "renormalised I2 length over its optimal length (eq 10)"),
    Variable("i1i3_length_ratio", "1", "I1/I3 length over its optimal length"),
    Variable("i2_hz", "Hz", "I2 stimulation frequency"),
    Variable("i1i3_hz", "Hz", "I1/I3 stimulation frequency"),
    Variable("a_i2", "1", "I2 activation state a (eq 6b)"),
    Variable("a_i1i3", "1", "I1/I3 activation state a (eq 6b)"),
)

SUMMARY: tuple[Variable, ...] = (
    Variable("status", "", "outcome of the run: 'ok' or the name of the failure"),
    Variable("message", "", "readable reason of the outcome"),
    Variable("peak_protraction_bml", "BML", "largest displacement from rest over the output samples"),
    Variable("peak_time_s", "s", "time of the peak (the plateau rule of buccalmass.summary)"),
    Variable("i1i3_protraction_impulse_ns", "N s", "I1/I3's axial impulse on the sphere up to the peak time"),
    Variable("i1i3_protracts", "1", "I1/I3 assisted protraction (impulse up to the peak > 0)"),
    Variable("i1i3_active_impulse_ns", "N s", "integral of the active part of I1/I3's axial force while Act_I1I3 > 0"),
    Variable("i1i3_active_time_s", "s", "time during which Act_I1I3 > 0"),
    Variable("final_x_bml", "BML", "displacement from rest at the end of the run (the last state, also of a summary-only run)"),
    Variable("final_act_i2", "1", "I2 activation Act (eq 6c) at the end of the run"),
    Variable("final_act_i1i3", "1", "I1/I3 activation Act (eq 6c) at the end of the run"),
    Variable("final_maxwell_force_n", "N", "force in the hinge's Maxwell element at the end of the run"),
    Variable("steps", "1", "integration steps (accepted and rejected)"),
    Variable("rhs_evaluations", "1", "right-hand-side evaluations"),
    Variable("integration_error_bml", "BML", "largest difference of x_bml from a run of the same form at 10x tighter tolerance (NaN: not checked)"),
    Variable("form_difference_bml", "BML", "largest difference of x_bml between the full and the quasi-static form (NaN: not compared)"),
    Variable("form_difference_time_s", "s", "first time the two forms differ by more than 0.005 BML (NaN: never, or not compared)"),
)

#: Time courses of a closed-loop run beyond :data:`TIME_COURSES` (there ``i2_hz``, ``i1i3_hz`` are the controller's motor output).
LOOP_COURSES: tuple[Variable, ...] = (
    Variable("load_n", "N", "force of the external load on the odontophore, anterior positive"),
    Variable("grasp", "1", "grasp state g"),
    Variable("seaweed_attached", "1", "seaweed held in the tether (1) or broken (0)"),
)

#: Summary variables of a closed-loop run beyond :data:`SUMMARY`.
LOOP_SUMMARY: tuple[Variable, ...] = (
    Variable("n_events", "1", "neuron changes in the event log"),
    Variable("located_events", "1", "state events located on the dense output"),
    Variable("longest_quiet_s", "s", "longest time without a neuron change"),
)

#: The event log of a closed-loop run (member x event, padded with NaN / "" / -1 after ``n_events``).
EVENT_LOG: tuple[Variable, ...] = (
    Variable("event_time_s", "s", "time of a neuron change (located to 1e-10 s)"),
    Variable("event_neuron", "", "neuron that changed"),
    Variable("event_value", "1", "its new value (0/1)"),
)

VARIABLES: dict[str, Variable] = {v.name: v for v in TIME_COURSES + SUMMARY + LOOP_COURSES + LOOP_SUMMARY + EVENT_LOG}
#: ``{name: unit}`` of every output variable, and ``time`` [s].
UNITS: dict[str, str] = {"time": "s", **{v.name: v.unit for v in VARIABLES.values()}}

_DTYPES = {"status": object, "message": object, "i1i3_protracts": bool, "steps": np.int64, "rhs_evaluations": np.int64,
           "n_events": np.int64, "located_events": np.int64, "event_neuron": object, "event_value": np.int8}
_COURSES = TIME_COURSES + LOOP_COURSES
_SUMMARIES = SUMMARY + LOOP_SUMMARY
#: Per kind of variable (for build_arrays): name -> (its place in the schema's order, its dtype)
_ORDER = {kind: {v.name: (i, _DTYPES.get(v.name, float)) for i, v in enumerate(variables)}
          for kind, variables in (("courses", _COURSES), ("summary", _SUMMARIES), ("events", EVENT_LOG))}


def _attrs(name: str) -> dict[str, str]:
    var = VARIABLES[name]
    return {"units": var.unit, "long_name": var.description} if var.unit else {"long_name": var.description}


def build_arrays(courses: Mapping[str, np.ndarray], summary: Mapping[str, np.ndarray],
                 events: Mapping[str, np.ndarray] | None = None) -> dict[str, np.ndarray]:
    """The schema's variables as plain arrays, member first, in the schema's order and dtypes.

    ``courses``: time course name -> array (members x times), every name in :data:`TIME_COURSES`
    or :data:`LOOP_COURSES`; ``summary``: summary name -> array (members), every name in
    :data:`SUMMARY` or :data:`LOOP_SUMMARY`; ``events``: event log name -> array (members x
    events), names in :data:`EVENT_LOG`.  The one place that orders and types the outputs:
    :func:`build_dataset` wraps these arrays, and code that must not import xarray (a sweep's
    workers, a CSV writer) takes them as they are.

    Parameters
    ----------
    courses : mapping of str to numpy.ndarray
        Time courses, each shape (members, times), in the schema's units.
    summary : mapping of str to numpy.ndarray
        Summary values, each shape (members,).
    events : mapping of str to numpy.ndarray, optional
        Event logs, each shape (members, events).

    Returns
    -------
    dict of str to numpy.ndarray
        Every given variable, courses then summary then events in the schema's order, each
        with its schema dtype.

    Raises
    ------
    KeyError
        For a name not in the schema.
    """
    given = {"courses": courses, "summary": summary, "events": events or {}}
    unknown = [name for kind, values in given.items() for name in sorted(set(values) - _ORDER[kind].keys())]
    if unknown:
        raise KeyError(f"not in the output schema: {', '.join(unknown)}")
    out = {}
    for kind, values in given.items():
        order = _ORDER[kind]
        for name in sorted(values, key=order.__getitem__):
            out[name] = np.asarray(values[name], dtype=order[name][1])
    return out


def build_dataset(
    time: np.ndarray | None,
    courses: Mapping[str, np.ndarray],
    summary: Mapping[str, np.ndarray],
    *,
    single: bool,
    member_variables: Mapping[str, tuple[np.ndarray, dict]] | None = None,
    attrs: Mapping | None = None,
    events: Mapping[str, np.ndarray] | None = None,
    coords: Mapping[str, tuple] | None = None,
) -> xr.Dataset:
    """A Dataset of the schema.

    Parameters
    ----------
    time : array or None
        Output times [s]; None for a summary-only result (no ``time`` dimension).
    courses : mapping
        Time course name → array (members x times); every name must be in :data:`TIME_COURSES`.
    summary : mapping
        Summary name → array (members); every name must be in :data:`SUMMARY`.
    single : bool
        Drop the ``member`` dimension (one member).
    member_variables : mapping, optional
        Further per-member variables (name → (array, attributes)), e.g. the parameters that vary.
    attrs : mapping, optional
        Dataset attributes.
    events : mapping, optional
        Event log name → array (members x events); names in :data:`EVENT_LOG` (closed loop).
    coords : mapping, optional
        Further coordinates (name → (dims, values, attributes)), e.g. the controller's ``neuron``.

    Returns
    -------
    xarray.Dataset
        The variables with their schema attributes (units, long names), coordinates ``time``
        [s] and, unless ``single``, ``member``.
    """
    import xarray as xr  # here, not at import: the sweep command's process never builds a Dataset

    variables = {}
    events = events or {}
    arrays = build_arrays(courses, summary, events)
    for name, data in arrays.items():
        inner = ("time",) if name in courses else (EVENT,) if name in events else ()
        variables[name] = (inner if single else (MEMBER, *inner), data[0] if single else data, _attrs(name))
    for name, (data, var_attrs) in (member_variables or {}).items():
        variables[name] = ((), data[0], var_attrs) if single else ((MEMBER,), data, var_attrs)
    coords = dict(coords or {})
    if time is not None:
        coords["time"] = ("time", np.asarray(time, dtype=float), {"units": "s", "long_name": "time"})
    if not single:
        n = len(next(iter(summary.values())))
        coords[MEMBER] = (MEMBER, np.arange(n), {"long_name": "batch member"})
    return xr.Dataset(variables, coords=coords, attrs=dict(attrs or {}))
