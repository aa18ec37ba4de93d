"""Physical constants shared by every stage, so no module keeps its own copy.

The simulated world, the static loads, the axle-load message (kg on the bus) and the
estimator all use the same gravitational acceleration: standard gravity as defined in
ISO 80000-3 (also the value of the CGPM 1901 declaration), 9.80665 m/s^2. A test checks
that the shipped MJCF carries the same number.
"""

from __future__ import annotations

__all__ = ["GRAVITY", "MAX_SPEED"]

#: Standard gravity g_n [m/s^2] (ISO 80000-3); used for the simulated world and every load.
GRAVITY = 9.80665

#: Highest vehicle speed accepted as input [m/s] (216 km/h, far above any truck's
#: limiter): a larger number is almost certainly km/h given as m/s. The drive arguments
#: and scenario files refuse it; the estimator's level signal warns.
MAX_SPEED = 60.0
