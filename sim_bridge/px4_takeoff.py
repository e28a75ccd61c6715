"""PX4's multicopter takeoff, as its flight task, position controller and navigator run it.

Three pieces of PX4 (upstream main after v1.17), each a rule the bridge's PX4 follows:

- ``FlightTaskAuto``: the climb is a jerk-limited trajectory (``smoothing.JerkLimitedAxis``) limited
  to ``MPC_TKO_SPEED`` and ``MPC_TKO_SPEED / MPC_TKO_RAMP_T`` (0.5 m/s^2), that starts 0.7 m/s
  downwards (``reActivate`` on the ground) and whose height is held at the vehicle's own
  (``forceSetPosition``), so the position controller tracks its velocity only;
- ``TakeoffHandling``: no thrust for ``COM_SPOOLUP_TIME`` after arming, then the upward velocity
  limit ramps over ``MPC_TKO_RAMP_T`` from ``-g / MPC_Z_VEL_P_ACC`` (zero thrust) to the flight limit;
- the navigator: the takeoff is reached ``NAV_MC_ALT_RAD`` below its altitude and PX4 switches to
  Hold, which loiters where the climb's braking ends.

How Hold brakes is measured, not read: real SIH (``tests/data/real_sitl/px4_sih.json``) braked from
0.63 m/s to below 0.1 m/s in 1.55 s and 0.45 m (``scripts/takeoff_profile.py``), about the takeoff's own
0.5 m/s^2 with ``MPC_JERK_AUTO``, and stopped 0.24 m below a 2.5 m takeoff without overshoot (a node's
``--auto`` flight: its setpoint 0.33 m).
"""

from __future__ import annotations

from dataclasses import dataclass

from sim_bridge.params import Params
from sim_bridge.smoothing import JerkLimitedAxis

GROUND_START_VZ = -0.7  # m/s, z up: FlightTaskAuto::reActivate on the ground


@dataclass(frozen=True)
class TakeoffLimits:
    """The PX4 parameters the takeoff reads (z up, SI units)."""

    speed: float  # MPC_TKO_SPEED
    ramp_s: float  # MPC_TKO_RAMP_T
    jerk: float  # MPC_JERK_AUTO
    accel_up: float  # MPC_ACC_UP_MAX
    auto_up: float  # MPC_Z_V_AUTO_UP
    spoolup_s: float  # COM_SPOOLUP_TIME
    acceptance_m: float  # NAV_MC_ALT_RAD

    @classmethod
    def from_params(cls, params: Params) -> TakeoffLimits:
        return cls(params["MPC_TKO_SPEED"], params["MPC_TKO_RAMP_T"], params["MPC_JERK_AUTO"],
                   params["MPC_ACC_UP_MAX"], params["MPC_Z_V_AUTO_UP"],
                   params["COM_SPOOLUP_TIME"], params["NAV_MC_ALT_RAD"])


class Px4Takeoff:
    """One takeoff from height ``z`` to ``target_z``: ``step`` each control step until ``reached``, then
    ``brake`` and ``braking_step`` in Hold."""

    def __init__(self, limits: TakeoffLimits, target_z: float, z: float, vz: float, on_ground: bool,
                 now_s: float, armed_at_s: float, zero_thrust_vz: float, climb_limit: float) -> None:
        self.limits = limits
        self.target_z = target_z
        accel = min(limits.accel_up, limits.speed / limits.ramp_s)
        self.axis = JerkLimitedAxis(limits.jerk, accel, limits.speed, vel=GROUND_START_VZ if on_ground else vz,
                                    pos=z)
        self.ramp_start_s = max(now_s, armed_at_s + limits.spoolup_s)
        self.zero_thrust_vz = zero_thrust_vz
        self.climb_limit = climb_limit  # MPC_Z_VEL_MAX_UP: the limit once the ramp is over
        acceptance = limits.acceptance_m
        if 0.0 < target_z - z < acceptance:  # navigator: half the takeoff height when it is lower
            acceptance = (target_z - z) / 2.0
        self.reached_z = target_z - acceptance

    def spooling(self, now_s: float) -> bool:
        """Before the ramp PX4 asks for no thrust and resets its integrators."""
        return now_s < self.ramp_start_s

    def ramping(self, now_s: float) -> bool:
        """In the ramp PX4 drops the acceleration feed-forward (``MulticopterPositionControl``)."""
        return self.ramp_start_s <= now_s < self.ramp_start_s + self.limits.ramp_s

    def up_limit(self, now_s: float) -> float:
        """``TakeoffHandling::updateRamp``: the upward velocity limit, negative (no thrust) at first."""
        progress = (now_s - self.ramp_start_s) / self.limits.ramp_s
        if progress <= 0.0:
            return self.zero_thrust_vz
        if progress >= 1.0:
            return self.climb_limit
        start, end = self.zero_thrust_vz, 1.2 * self.limits.auto_up
        return min(start + progress * (end - start), self.climb_limit)

    def step(self, dt: float, z: float) -> tuple[float, float, float]:
        """Height, climb rate and acceleration of the reference for the vehicle now at ``z``."""
        self.axis.update(dt)
        self.axis.x = z  # forceSetPosition: the climb is flown on velocity
        self.axis.head_for(self.target_z - z)
        return self.axis.x, self.axis.v, self.axis.a

    def reached(self, z: float) -> bool:
        return z > self.reached_z

    def brake(self) -> None:
        """Hold engaged: the trajectory stops, within the takeoff's limits (as SIH braked)."""
        self.axis.set_velocity(0.0)

    def braking_step(self, dt: float) -> tuple[float, float, float, bool]:
        """Height, climb rate, acceleration of the braking reference, and whether it has stopped."""
        self.axis.update(dt)
        stopped = abs(self.axis.v) < 1e-3 and abs(self.axis.a) < 1e-3
        return self.axis.x, self.axis.v, self.axis.a, stopped


@dataclass(frozen=True)
class ClimbProfile:
    """What ``scripts/takeoff_profile.py`` and the tests compare of a takeoff (heights above its start)."""

    climb_m: float  # from the start to the end of the trace
    peak_rate_mps: float
    liftoff_to_90_s: float  # lift-off (15 cm up: SIH's height estimate creeps 9 cm first) to 90 % of the climb
    above_end_m: float  # how far the vehicle rose above where it ended

    @classmethod
    def of(cls, trace: list[tuple[float, float, float]]) -> ClimbProfile:
        """``trace``: (t s, height m, climb rate m/s) from the start of the takeoff."""
        start, end = trace[0][1], trace[-1][1]
        climb = end - start
        lift = next(t for t, z, _ in trace if z - start >= 0.15)
        t90 = next(t for t, z, _ in trace if z - start >= 0.9 * climb)
        return cls(climb, max(v for *_, v in trace), t90 - lift, max(z for _, z, _ in trace) - end)
