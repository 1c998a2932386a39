"""lambda-output inversion (De Luca, Lucibello & Ulivi): models, lambda0, zero dynamics,
open-loop generators, closed loop, and the firmware's model of the rack arm."""
