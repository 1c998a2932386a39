"""flexarm: feed-forward and correction tables for light flexible arms.

Library modules (usable without the CLI):
  config     strict TOML configs, one schema per kind of system
  outputs    atomic, all-or-nothing output directories
  laplace    numerical inverse Laplace transforms (Hosono + Euler, fixed Bromwich line)
  beam       exact Laplace-domain model of a beam on a DC-motor-driven rack (Sasaki & Inooka)
  plant      finite-element time-domain model for verification and SIL
  statics    recursive compliance and set-point correction (Bicchi & Melchiorri)
  inversion  lambda-output inversion and zero dynamics (De Luca, Lucibello & Ulivi)
  codegen    C tables for the firmware
"""

__version__ = "0.1.0"
