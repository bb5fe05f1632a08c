"""The model against animal measurements: ``buccalmass validate`` (docs/validation.md).

* :mod:`.metrics` - each metric of a feeding cycle, defined once (cycle period, protraction
  fraction, range of motion, peak protraction and its phase, loaded lengthening, the cycle
  normalised to phase 0..1);
* :mod:`.animals` - the animals' numbers (``data/animal_data.toml``, cited) and users' own
  files (``--data``);
* :mod:`.equivalence` - two one-sided tests (TOST) with bounds set for a stated power;
* :mod:`.model` - the metrics on the built-in behaviours (closed-loop presets with and without
  loads, the synthetic recordings);
* :mod:`.report` - the comparison, why each miss is a miss, and the output folder.
"""
