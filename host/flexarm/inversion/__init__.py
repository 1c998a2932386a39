"""lambda-output inversion (De Luca, Lucibello & Ulivi): models, lambda0, zero dynamics,
open-loop generators, closed loop, and the firmware's model of the rack arm.

Modules: general (eq. 1-7), spring_link (model 1, De Luca, Lucibello & Ulivi's case study), rack (model 2, the
rack arm with N assumed modes), exact (the distributed beam's zeros and lambda reference),
firmware (fa_model_t, references, closed-loop pre-check), report, plots, deluca (Fig. 4-8).
"""

from .firmware import UnstableZeroDynamics, closed_loop_check, firmware_model, firmware_references
from .rack import lambda0 as rack_lambda0
from .rack import rack_arm
from .spring_link import SpringLink

__all__ = [
    "UnstableZeroDynamics",
    "closed_loop_check",
    "firmware_model",
    "firmware_references",
    "rack_lambda0",
    "rack_arm",
    "SpringLink",
]
