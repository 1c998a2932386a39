"""System identification of the rack arm from its own logs (`flexarm identify`).

- `excitation`: the IDENT run the firmware plays (multisine table, friction ramp, hold gains,
  schedule);
- `log`: a candump log or a SIL signals.csv into per-step samples, the IDENT segment found and
  checked;
- `frf`: frequency responses per volt with coherence and noise level per line;
- `fit`: the exact model's physical parameters by weighted nonlinear least squares;
- `friction`: Coulomb friction and viscous damping from the ramp;
- `output`: the identified config, the report and the plot;
- `acceptance`: truth arms, the whole flow in the loop, tables before and after.
"""
