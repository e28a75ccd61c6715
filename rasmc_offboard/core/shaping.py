"""ArduPilot's shaping of an attitude target (``AC_AttitudeControl::input_shaping_angle``), one axis a step.

A square-root controller of gain ``1 / ATC_INPUT_TC`` and acceleration limit ``ATC_ACCEL_*_MAX``
gives the rate at which a shaped target should move toward the command; the target's rate slews
toward it at most at that acceleration, and the target moves at its rate. The bridge flies it as
ArduCopter's response to a companion's attitude target (``sim_bridge/attitude_shaping.py``); the
node shapes its rate setpoints' targets with it on ArduCopter (``onboard/rate_command.py``).
"""

from __future__ import annotations

import math

from rasmc_offboard.core.controllers.base import clamp, wrap_pi


def sqrt_controller(error: float, p: float, accel_max: float, dt: float) -> float:
    """ArduPilot's ``sqrt_controller``: ``p * error`` near zero; beyond ``accel_max / p^2`` the speed from
    which a constant deceleration ``accel_max`` still stops on the target (continuous in value and slope);
    ``accel_max <= 0``: linear. Never more than closes the error in ``dt``."""
    if accel_max <= 0.0:
        out = error * p
    elif p <= 0.0:
        out = math.copysign(math.sqrt(2.0 * accel_max * abs(error)), error)
    else:
        linear = accel_max / (p * p)
        if abs(error) > linear:
            out = math.copysign(math.sqrt(2.0 * accel_max * (abs(error) - linear / 2.0)), error)
        else:
            out = error * p
    if dt > 0.0 and abs(out) > abs(error) / dt:
        out = error / dt
    return out


def input_tc_gain(input_tc_s: float) -> float:
    """The square-root controller's gain for ``ATC_INPUT_TC``; as ArduPilot, 0 means 0.01 s."""
    return 1.0 / max(input_tc_s, 0.01)


def slew(current: float, desired: float, accel_max: float, dt: float) -> float:
    """The change that moves ``current`` toward ``desired`` by at most ``accel_max * dt`` (``accel_max <= 0``:
    all of it)."""
    step = accel_max * dt if accel_max > 0.0 else math.inf
    return clamp(desired - current, -step, step)


def shape_axis(angle: float, rate: float, commanded: float, gain: float, accel_max: float,
               dt: float) -> tuple[float, float, float]:
    """One step of the shaped target on one axis toward ``commanded``: its new angle and rate, and the
    rate's change (over ``dt``, the shaped target's angular acceleration)."""
    change = slew(rate, sqrt_controller(wrap_pi(commanded - angle), gain, accel_max, dt), accel_max, dt)
    rate += change
    return wrap_pi(angle + rate * dt), rate, change
