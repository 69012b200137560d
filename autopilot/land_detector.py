"""PX4's multicopter land detector, on sim time: ground contact -> maybe landed -> landed.

After ``src/modules/land_detector/MulticopterLandDetector.cpp`` and ``LandDetector.cpp``
(parameters ``land_detector_params_mc.c``). Each stage must hold for ``LNDMC_TRIG_TIME / 3``
before the next, as PX4's hystereses do:

- ground contact: |v_z| <= ``LNDMC_Z_VEL_MAX`` (x2.5 once maybe landed, PX4's relaxed check),
  |v_xy| <= ``LNDMC_XY_VEL_MAX``, the thrust low (<= MPC_THR_MIN + 0.3 (MPC_THR_HOVER -
  MPC_THR_MIN)) and, when the vertical speed is controlled, a descent commanded (PX4's
  ``_in_descend``: the velocity setpoint points down);
- maybe landed: ground contact, the thrust at the minimum (<= MPC_THR_MIN + 0.1 (hover - min)),
  not in free fall (|specific force| >= 2 m/s^2) and the roll/pitch rate <= ``LNDMC_ROT_MAX``;
- landed: maybe landed, held.

Leaving is immediate, as in PX4 (the hystereses are one-sided: ``LandDetector.cpp`` sets the
"from true" times to zero or a few samples): any failed ground-contact check ends "landed".
Plain code, no protocol; the drone calls :meth:`update` at the position-control rate.
"""

from __future__ import annotations

import math
from typing import NamedTuple

FREEFALL_ACC = 2.0  # m/s^2, LNDMC_FFALL_THR's default


class LandInputs(NamedTuple):
    """What one update reads: NED velocity [m/s], the vertical velocity setpoint (NaN when the
    vertical speed is not controlled), the collective thrust setpoint (0..1), roll/pitch rate
    norm [rad/s] and the specific force magnitude [m/s^2]."""

    vz: float
    vxy: float
    vz_setpoint: float
    thrust: float
    rate_xy: float
    specific_force: float


class LandDetector:
    """Landed / maybe landed / ground contact with PX4's stages. ``landed`` starts as given."""

    def __init__(self, landed: bool = True):
        self.landed = landed
        self.maybe_landed = landed
        self.ground_contact = landed
        self._since = [None, None, None]  # when each raw condition became true

    def _held(self, i: int, cond: bool, now: float, hold: float) -> bool:
        if not cond:
            self._since[i] = None
            return False
        if self._since[i] is None:
            self._since[i] = now
        return now - self._since[i] >= hold - 1e-9

    def update(self, now: float, inp: LandInputs, params, hover: float, thr_min: float) -> bool:
        """One detector cycle; returns ``landed``."""
        hold = params.LNDMC_TRIG_TIME / 3.0
        relax = 2.5 if self.maybe_landed else 1.0
        z_ok = abs(inp.vz) <= params.LNDMC_Z_VEL_MAX * relax
        xy_ok = inp.vxy <= params.LNDMC_XY_VEL_MAX
        low_thrust = inp.thrust <= thr_min + 0.3 * (hover - thr_min)
        descend = (not math.isfinite(inp.vz_setpoint)) or inp.vz_setpoint > 0.0 or self.maybe_landed
        contact_raw = z_ok and xy_ok and low_thrust and descend
        self.ground_contact = self._held(0, contact_raw, now, hold)
        min_thrust = inp.thrust <= thr_min + 0.1 * (hover - thr_min)
        rot_ok = inp.rate_xy <= math.radians(params.LNDMC_ROT_MAX) * relax
        not_falling = inp.specific_force >= FREEFALL_ACC
        maybe_raw = contact_raw and self.ground_contact and min_thrust and rot_ok and not_falling
        self.maybe_landed = self._held(1, maybe_raw, now, hold)
        self.landed = self._held(2, maybe_raw and self.maybe_landed, now, hold)
        if not contact_raw:
            self.landed = self.maybe_landed = self.ground_contact = False
        return self.landed

    def force_landed(self, now: float) -> None:
        """The state a vehicle resting on the ground boots in (PX4 boots landed)."""
        self.landed = self.maybe_landed = self.ground_contact = True
        self._since = [now - 1e3] * 3
