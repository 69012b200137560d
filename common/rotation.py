"""The paper's rotation R_B^W (Eq. 3, Euler sequence Z-X-Y), shared by both ends.

The vehicles' firmware (``autopilot.frames``) and the ground client (``mission.frames``) both
need it, and the ground client must not import the firmware, so the one definition lives here.
"""

from __future__ import annotations

import math

import numpy as np


def paper_rotation(phi: float, theta: float, psi: float) -> np.ndarray:
    """R_B^W of Eq. 3 = Rz(psi) Rx(phi) Ry(theta): body FLU -> world W (ENU).

    Its third column at phi = psi = 0 is (sin theta, 0, cos theta): a positive pitch tilts the
    thrust towards +X_B.
    """
    cph, sph = math.cos(phi), math.sin(phi)
    cth, sth = math.cos(theta), math.sin(theta)
    cps, sps = math.cos(psi), math.sin(psi)
    return np.array(
        [
            [cps * cth - sph * sps * sth, -cph * sps, cps * sth + sph * sps * cth],
            [cth * sps + cps * sph * sth, cph * cps, sps * sth - cps * cth * sph],
            [-cph * sth, sph, cph * cth],
        ]
    )
