"""The simulated autopilot: modes, arming, offboard rules, failsafes, ground, inner loop.

Everything here is in the paper frame (ENU, FLU, z up) and in simulated time; the MAVLink
side (``vehicle_link.py``) converts at the boundary with ``rasmc_offboard.core.frames``. The
behaviour follows PX4 (or ArduPilot Copter with that personality) where a client can see it:

- Arming: refused (TEMPORARILY_REJECTED) after a crash, in flight-only modes, or in OFFBOARD
  without a setpoint stream; disarming in the air needs the force code 21196. Auto-disarm
  ``COM_DISARM_LAND`` after landing, ``COM_DISARM_PRFLT`` if no takeoff follows arming.
- Modes while disarmed (PX4 >= 1.14): any mode is taken, OFFBOARD with no stream included; the checks
  move to arming (``takes_any_mode_now``). Armed in AUTO.TAKEOFF (chosen, or set by a NAV_TAKEOFF while
  disarmed), the vehicle takes off.
- OFFBOARD (PX4): entered only while the last setpoint is younger than ``COM_OF_LOSS_T`` (PX4's
  ``offboard_control_mode`` freshness check; there is no "one second of stream" rule, whatever
  older notes say); left after ``COM_OF_LOSS_T`` without one, for the mode ``COM_OBL_RC_ACT``
  names, or with no RC for its manual fallbacks, ``NAV_RCL_ACT``'s (``core.modes.px4_offboard_loss_action``).
  Every DO_SET_MODE is answered twice, ACCEPTED and then the result, as real PX4 does.
  Disarmed, PX4 returns to the mode the user (a DO_SET_MODE, SET_MODE or the RC) last chose, of those
  that can arm (not AUTO.LAND or AUTO.RTL).
  SET_ACTUATOR_CONTROL_TARGET acts only when the bridge announces PX4 <= 1.13 (``--px4-version``);
  newer PX4 has no handler, and such a stream is no proof of life.
- GUIDED and GUIDED_NOGPS (ArduPilot): both fly SET_ATTITUDE_TARGET, as ArduCopter does; attitude
  setpoints time out after ``GUID_TIMEOUT`` into level hold. Throttle is divided by the cosine of
  the tilt (``ATC_ANGLE_BOOST``). SET_ACTUATOR_CONTROL_TARGET is ignored (no handler).
- Inner loop: PX4-style attitude P + rate PID (``PidAttitude``) at ``inner_hz``; position
  modes fly ``PidPosition`` (PX4's MPC cascade) at ``position_hz``.
- Ground: the plant has none, so the vehicle rests on the plane ``z = 0`` below the scenario's
  start point, and a scenario that starts in the air is reached with a takeoff: while it cannot
  lift off the plant is not advanced, and a
  touchdown resets it to rest there. A touchdown faster than ``CRASH_SPEED_MPS``, or a tilt
  beyond FD_FAIL_R/P for ``TIP_TIME_S`` (PX4's failure detector), is a crash: motors off.
- Failure injection (PX4 SYSTEM_MOTOR): OFF, STUCK (held at its last thrust) and WRONG
  (half thrust) act on the motor thrusts through a quad-X mixer; PX4 itself supports OFF and
  makes WRONG a bad ESC report only, which has no physical effect a simulator could show.

Scenario time 0 is the moment the companion can first see that it has control: the first
HEARTBEAT that shows its mode (PX4 OFFBOARD, ArduPilot GUIDED_NOGPS; ArduPilot sends one at the
change, PX4 at its next 1 Hz beat), or in ArduPilot GUIDED the first setpoint it flies. The node
starts its trajectory on that HEARTBEAT, so the scenario's disturbances and faults meet the
trajectory where the offline run has them. ``origin_s`` is set then, and the plant's
perturbations are offset to match however often the ground resets the plant.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

from rasmc_offboard.core.controllers.base import ThrustLimits, clamp, wrap_pi
from rasmc_offboard.core.controllers.pid import PidAttitude, PidPosition
from rasmc_offboard.core.modes import px4_offboard_loss_action
from rasmc_offboard.core.profile import Profile
from rasmc_offboard.core.scenario import Scenario
from rasmc_offboard.core.types import AttitudeTarget, ControlInput, Reference, VehicleState
from sim_bridge.attitude_shaping import ArduPilotShaping, Px4Response, angle_boost
from sim_bridge.home import HOME_ALT_M
from sim_bridge.mixer import Mixer
from sim_bridge.modes import Behaviour, Mode, Personality
from sim_bridge.params import Params
from sim_bridge.plant import Plant
from sim_bridge.px4_hold import HoldApproach
from sim_bridge.px4_takeoff import Px4Takeoff, TakeoffLimits

# MAV_RESULT
ACCEPTED, TEMPORARILY_REJECTED, DENIED, UNSUPPORTED, FAILED = 0, 1, 2, 3, 4
FORCE_MAGIC = 21196
MAV_TYPE_ONBOARD_CONTROLLER = 18

OFFBOARD_MAX_GAP_S = 0.5  # a gap longer than this starts a new stream (the status JSON's stream age)
CRASH_SPEED_MPS = 3.0  # touchdown faster than this is a hard impact
TIP_TIME_S = 0.3  # PX4 FD_FAIL_R_TTRI / FD_FAIL_P_TTRI
LANDED_SPEED_MPS = 0.3
TAKEOFF_DONE_M = 0.15  # within this of the takeoff altitude: takeoff complete
HOLD_APPROACH_MIN_MPS = 0.05  # PX4's Hold entered faster than this flies to its stop point
MIN_THRUST = 0.12  # PX4 MPC_THR_MIN
# ... but at most this share of the hover thrust: an airframe set up for an overpowered vehicle keeps its
# minimum below hover, or it cannot descend (the paper profile's 100 N hovers at 0.118: at 0.12 its LAND
# climbed for ever, 5 km in a lockstep test that waited out the node's 60 s landing timeout).
MIN_THRUST_HOVER_SHARE = 0.5
TILT_MAX_RAD = math.radians(45.0)  # PX4 MPC_TILTMAX_AIR
RTL_ALT_ACCEPT_M = 0.3  # Return: altitude reached within this
RTL_HOME_REACHED_M = 0.5  # Return: over home within this

LANDED_UNDEFINED, ON_GROUND, IN_AIR, TAKEOFF, LANDING = 0, 1, 2, 3, 4


@dataclass
class Setpoint:
    """The companion's latest command, in the paper frame.

    kind: ``attitude`` (roll, pitch, yaw + thrust), ``rates`` (p, q, r + thrust), ``position``
    (a ``Reference`` with ``hold_axes`` that track the vehicle instead of the reference),
    ``torque`` (normalised roll/pitch/yaw torque + thrust, FLU), ``climb`` (ArduPilot: attitude
    with a climb rate instead of a thrust).
    """

    kind: str
    thrust: float = 0.0  # normalised 0..1, or the climb rate (m/s, up) for ``climb``
    roll: float = 0.0
    pitch: float = 0.0
    yaw: float = 0.0
    rates: tuple[float, float, float] = (0.0, 0.0, 0.0)
    torque: tuple[float, float, float] = (0.0, 0.0, 0.0)
    reference: Reference | None = None
    hold_axes: tuple[bool, bool, bool] = (False, False, False)
    yaw_rate: float | None = None


@dataclass
class Counters:
    setpoints: int = 0
    setpoints_rejected: int = 0
    setpoints_ignored: int = 0  # of a kind this autopilot has no handler for
    offboard_requests_after_override: int = 0
    failsafes: int = 0
    crashes: int = 0
    failures_injected: int = 0
    events: list[str] = field(default_factory=list)


def default_takeoff_text(alt_m: float) -> str:
    """PX4's STATUSTEXT when a takeoff flies ``MIS_TAKEOFF_ALT`` (navigator/takeoff.cpp)."""
    return f"Using default takeoff altitude: {alt_m:.1f} m"


def true_mass_gravity(kind: str, profile: Profile) -> tuple[float, float]:
    """The simulated vehicle's real mass and gravity (for the true hover thrust)."""
    if kind == "f450" and profile.plant.f450 is not None:
        return profile.plant.f450.mass_kg, profile.plant.f450.gravity_mps2
    if profile.plant.paper is not None:
        return profile.plant.paper.mass_kg, profile.plant.paper.gravity_mps2
    return profile.vehicle.mass_kg, profile.vehicle.gravity_mps2


def motor_mixer(kind: str, profile: Profile, full_thrust_n: float) -> Mixer:
    """The quad-X through which motor failures act.

    The F450 has its own geometry. The paper's reduced model has none, so it is given a
    notional X whose authority matches the profile's torque limits at a quarter of full
    thrust per motor: roll/pitch ``2 a F_max`` and yaw ``2 k F_max`` equal ``torque_max_nm``.
    """
    if kind == "f450" and profile.plant.f450 is not None:
        return Mixer.from_params(profile.plant.f450)
    f_max = full_thrust_n / 4.0
    t_roll, _, t_yaw = profile.limits.torque_max_nm
    return Mixer(math.sqrt(2.0) * t_roll / (2.0 * f_max), t_yaw / (2.0 * f_max), 0.0, f_max)


class Autopilot:
    def __init__(self, plant: Plant, plant_kind: str, profile: Profile, scenario: Scenario,
                 personality: Personality, inner_hz: float, px4_version: tuple[int, int] = (1, 14)) -> None:
        self.plant = plant
        self.px4_version = px4_version
        self.profile = profile
        self.scenario = scenario
        self.personality = personality
        self.dt = plant.dt
        mass, gravity = true_mass_gravity(plant_kind, profile)
        self.gravity = gravity
        finite_max = plant.thrust_max_n()
        self.full_thrust_n = finite_max if math.isfinite(finite_max) else profile.limits.thrust_max_n
        self.hover_thrust = mass * gravity / self.full_thrust_n
        self.params = Params(personality.name, round(self.hover_thrust, 4))
        self.mixer = motor_mixer(plant_kind, profile, self.full_thrust_n)
        gains = profile.controllers.pid
        self.inner_hz = inner_hz
        self.inner = PidAttitude(gains, profile.vehicle.inertia_kgm2, profile.limits.torque_max_nm, inner_hz)
        # ArduCopter's input shaping is the autopilot's, on any airframe. PX4's lag was fitted to SIH's
        # 1 kg quad and stands in for its airframe: it belongs to the F450-class plant, not the paper's model.
        self.shaping: Px4Response | ArduPilotShaping | None = (
            ArduPilotShaping(inner_hz) if not personality.is_px4 else
            Px4Response(inner_hz) if plant_kind == "f450" else None)
        self.position_hz = min(profile.loops.position_hz, inner_hz)
        self.position = PidPosition(gains, gravity, self._thrust_limits(), self.position_hz)
        self.torque_max = profile.limits.torque_max_nm
        self.ground_z = 0.0
        x0, y0, _ = scenario.initial.position_m
        self.home = (x0, y0, self.ground_z, scenario.initial.yaw_rad)
        plant.reset((x0, y0, self.ground_z), scenario.initial.yaw_rad)
        self.steps = 0
        self._plant_offset_steps = 0  # bridge steps minus plant steps (ground holds and resets)
        self.counters = Counters()
        self.mode: Mode = personality.by_name(personality.initial_mode)
        self.after_disarm: Mode = self.mode  # PX4 returns to it when disarmed (``_choose``)
        self.activity = self.mode.behaviour  # ArduPilot flies TAKEOFF while its mode stays GUIDED
        self.armed = False
        self.crashed = False
        self.on_ground = True
        self.ever_airborne = False
        self.landed_since: float | None = 0.0
        self.armed_at = 0.0
        self.origin_s: float | None = None  # scenario time 0, in bridge time
        self.pilot_override = False
        self._pilot_switch_done = False
        self.setpoint: Setpoint | None = None
        self.setpoint_t: float | None = None
        self._stream_start: float | None = None
        self.hold_ref = Reference(x0, y0, self.ground_z, psi=scenario.initial.yaw_rad)
        self._takeoff_alt = 0.0
        self._px4_climb: Px4Takeoff | None = None  # PX4's takeoff under way (``px4_takeoff``)
        self._px4_braking: Px4Takeoff | None = None  # ... and its braking in Hold once reached
        self._px4_approach: HoldApproach | None = None  # PX4's Hold flying to its stop point
        # A NAV_TAKEOFF taken while disarmed (PX4 >= 1.14): its height, and what PX4 says of it once armed
        self._takeoff_on_arming: tuple[float, tuple[tuple[int, str], ...]] | None = None
        self._tip_since: float | None = None
        self.motor_fault: dict[int, str] = {}
        self._stuck: dict[int, float] = {}
        self.u = ControlInput()
        self._target = AttitudeTarget(0.0, 0.0, 0.0, self.home[3])
        self._position_every = max(1, round(inner_hz / self.position_hz))
        self._tick = 0
        self._climb_integral = 0.0
        self._stale_hold = False
        self._offboard_lost = False  # PX4's offboard-loss failsafe has fired for the stream that stopped
        self._companion_heard_t: float | None = None  # the onboard computer's last HEARTBEAT, wall clock
        self._companion_lost = False
        # A pilot's RC exists only in a scenario with a pilot switch: PX4's manual fallbacks need one
        self.rc_present = scenario.pilot_switch is not None
        self.state = plant.measured_state()
        # A mode change since the link last looked: an extra HEARTBEAT, as ArduCopter sends one
        # (Copter::set_mode, mode.cpp). PX4 sends none: its HEARTBEAT is a constant 1 Hz stream
        # (mavlink_main.cpp, streams/HEARTBEAT.hpp; SIH showed OFFBOARD 0.5-0.7 s after the ACK).
        self.mode_beat_due = False
        self._clock_on_heartbeat = False  # in the companion's mode, not yet shown in a HEARTBEAT
        self.statustexts: list[tuple[int, str]] = []  # (MAV_SEVERITY, text) for the bridge to send
        self._rtl_phase = "idle"  # PX4 Return: climb, move, descend, hold, land, idle
        self._rtl_alt = 0.0  # its return altitude above home
        self._rtl_hold_since = 0.0

    # --- time ----------------------------------------------------------------------------

    @property
    def t(self) -> float:
        return self.steps * self.dt

    def scenario_time(self) -> float | None:
        return None if self.origin_s is None else self.t - self.origin_s

    def _sync_origin(self) -> None:
        """Keep the plant's perturbation clock on scenario time across ground holds and resets."""
        if self.origin_s is not None:
            self.plant.perturbations.origin_s = self.origin_s - self._plant_offset_steps * self.dt

    # --- parameters ----------------------------------------------------------------------

    def _thrust_limits(self) -> ThrustLimits:
        """What PX4's MPC believes: its mass is whatever MPC_THR_HOVER implies (it never knows kg)."""
        hover = self.params["MPC_THR_HOVER" if self.personality.is_px4 else "MOT_THST_HOVER"]
        mass = hover * self.full_thrust_n / self.gravity
        min_thrust = min(MIN_THRUST, MIN_THRUST_HOVER_SHARE * hover) * self.full_thrust_n
        return ThrustLimits(mass, TILT_MAX_RAD, min_thrust, self.full_thrust_n,
                            self.profile.limits.vertical_accel_min_mps2)

    def param_changed(self, name: str) -> None:
        if name in ("MPC_THR_HOVER", "MOT_THST_HOVER"):
            self.position.limits = self._thrust_limits()

    # --- events --------------------------------------------------------------------------

    def say(self, severity: int, text: str) -> None:
        """A STATUSTEXT for every link (and an event): what PX4 or ArduPilot would tell a ground station."""
        self.statustexts.append((severity, text))
        self._event(f"said: {text}")

    def heard_heartbeat(self, mav_type: int) -> None:
        """An onboard computer's HEARTBEAT (MAV_TYPE_ONBOARD_CONTROLLER, the node's): PX4 says when they stop
        for ``COM_OBC_LOSS_T`` and when they come back (``Commander.cpp``; no failsafe of its own). On the wall
        clock, as a ground station's: a node beats once a wall second while a lockstep flight runs faster."""
        if mav_type != MAV_TYPE_ONBOARD_CONTROLLER or not self.personality.is_px4:
            return
        if self._companion_lost:
            self._companion_lost = False
            self.say(6, "Onboard controller regained")
        self._companion_heard_t = time.monotonic()

    def _watch_companion(self) -> None:
        heard = self._companion_heard_t
        if heard is not None and not self._companion_lost and time.monotonic() - heard > self.params["COM_OBC_LOSS_T"]:
            self._companion_lost = True
            self.say(2, "Connection to mission computer lost")

    def _event(self, text: str) -> None:
        self.counters.events.append(f"{self.t:.3f} {text}")

    def _enter(self, mode: Mode, why: str) -> None:
        if mode.name == self.mode.name and self.activity == mode.behaviour:
            return
        self.mode = mode
        self.activity = mode.behaviour
        self._px4_climb = self._px4_braking = self._px4_approach = None
        self.position.vmax_up = self.profile.controllers.pid.position.velocity_max_up_mps  # a takeoff ramp ends
        st = self.state
        if mode.behaviour in (Behaviour.POSITION, Behaviour.ALTITUDE, Behaviour.OFFBOARD, Behaviour.RETURN,
                              Behaviour.LAND, Behaviour.MANUAL):
            self.hold_ref = Reference(st.x, st.y, st.z, psi=st.psi)
        if mode.name == "AUTO.LOITER" and self.personality.is_px4 and not self.on_ground:
            self.hold_ref = self._px4_stop_point(st)
            if math.hypot(st.vx, st.vy) > HOLD_APPROACH_MIN_MPS:
                p = self.params
                self._px4_approach = HoldApproach(st.x, st.y, st.vx, st.vy, self.hold_ref, p["MPC_JERK_AUTO"],
                                                  p["MPC_ACC_HOR"], p["MPC_XY_CRUISE"])
        if mode.behaviour == Behaviour.RETURN:
            self._start_return(st)
        self._clock_on_heartbeat = mode.name == self.personality.companion_mode
        self.mode_beat_due = not self.personality.is_px4
        self._event(f"mode {mode.name} ({why})")

    def _px4_stop_point(self, st: VehicleState) -> Reference:
        """PX4's Hold loiters where a multicopter's braking ends, not where Hold was engaged
        (``Navigator::preproject_stop_point``: ``v (v / (2 MPC_ACC_HOR) + 0.6 s)`` along the course, the
        0.6 s being its acceleration delay ``0.6 MPC_JERK_AUTO`` over ``MPC_JERK_AUTO``; real SIH from
        2.53 m/s travelled 2.91 m, ``docs/real-sitl.md``)."""
        v = math.hypot(st.vx, st.vy)
        if v < 1e-6:
            return Reference(st.x, st.y, st.z, psi=st.psi)
        distance = v * (v / (2.0 * self.params["MPC_ACC_HOR"]) + 0.6)
        return Reference(st.x + distance * st.vx / v, st.y + distance * st.vy / v, st.z, psi=st.psi)

    def heartbeat_sent(self) -> None:
        """A HEARTBEAT went to the companion: the first that shows its mode starts the scenario."""
        if self._clock_on_heartbeat:
            self._clock_on_heartbeat = False
            self._start_scenario_clock("first HEARTBEAT in the companion's mode")

    def _start_scenario_clock(self, why: str) -> None:
        if self.origin_s is None:
            self.origin_s = self.t
            self._sync_origin()
            self._event(f"scenario time 0 ({why})")

    # --- commands (MAV_RESULT) -----------------------------------------------------------

    def offboard_stream_ok(self) -> bool:
        """PX4's proof of life: the last setpoint is younger than ``COM_OF_LOSS_T``."""
        return self.setpoint_t is not None and self.t - self.setpoint_t <= self.params["COM_OF_LOSS_T"]

    @property
    def acts_on_actuator_setpoints(self) -> bool:
        """PX4 up to 1.13 had a SET_ACTUATOR_CONTROL_TARGET handler; newer PX4 and ArduPilot have none."""
        return self.personality.is_px4 and self.px4_version <= (1, 13)

    @property
    def px4_user_mode_intention(self) -> bool:
        """PX4 from 1.14 (``commander/UserModeIntention.cpp``): any mode is taken while disarmed ("Always
        allow mode change while disarmed"), the mode is checked when arming instead, and failsafes act only
        armed. Real PX4 SIH (v1.18-dev) took OFFBOARD with no setpoint stream, AUTO.TAKEOFF, AUTO.LAND,
        AUTO.RTL and POSCTL disarmed, then refused to arm in OFFBOARD and AUTO.LAND, and took off when armed
        in AUTO.TAKEOFF (docs/real-sitl.md)."""
        return self.personality.is_px4 and self.px4_version >= (1, 14)

    @property
    def takes_any_mode_now(self) -> bool:
        return self.px4_user_mode_intention and not self.armed

    def _choose(self, mode: Mode, why: str) -> None:
        """The user (a command, the RC) chose ``mode``: enter it, and keep it as the mode PX4 returns to when
        disarmed unless it prevents arming (AUTO.LAND, AUTO.RTL: ``mode_requirements.cpp``;
        ``UserModeIntention.cpp``). Real SIH, landed by AUTO.LAND after a takeoff: disarmed in AUTO.LOITER."""
        if mode.behaviour not in (Behaviour.LAND, Behaviour.RETURN):
            self.after_disarm = mode
        self._enter(mode, why)

    def set_mode(self, mode: Mode) -> int:
        if mode.behaviour == Behaviour.OFFBOARD and self.pilot_override:
            self.counters.offboard_requests_after_override += 1
        if not self.takes_any_mode_now:
            if mode.behaviour == Behaviour.OFFBOARD and self.personality.is_px4 and not self.offboard_stream_ok():
                return TEMPORARILY_REJECTED
            if mode.behaviour == Behaviour.TAKEOFF and not self.armed:
                return TEMPORARILY_REJECTED
        if self.crashed and mode.behaviour != Behaviour.MANUAL:
            return TEMPORARILY_REJECTED
        self._takeoff_on_arming = None
        self._choose(mode, "commanded")
        if mode.behaviour == Behaviour.TAKEOFF and self.armed:
            self._start_takeoff(self.params["MIS_TAKEOFF_ALT"] if self.personality.is_px4 else 2.5)
        return ACCEPTED

    @property
    def would_arm(self) -> bool:
        """An arming request would pass the checks now (disarmed, not forced): on the ground, not crashed,
        and in a mode that can arm (not LAND or RTL; PX4's OFFBOARD only with a fresh setpoint stream).
        PX4 reports this as SYS_STATUS's pre-arm check bit (``telemetry.py``)."""
        if self.crashed or not self.on_ground:
            return False
        b = self.mode.behaviour
        if b in (Behaviour.LAND, Behaviour.RETURN):
            return False
        return not (b == Behaviour.OFFBOARD and self.personality.is_px4 and not self.offboard_stream_ok())

    def arm(self, force: bool) -> int:
        if self.armed:
            return ACCEPTED
        if not force and not self.would_arm:
            return TEMPORARILY_REJECTED
        self.armed = True
        self.armed_at = self.t
        self.ever_airborne = False
        self.inner.reset()
        self.position.reset()
        st = self.state
        self.hold_ref = Reference(st.x, st.y, st.z, psi=st.psi)
        self._event("armed")
        if self.mode.behaviour == Behaviour.TAKEOFF:  # chosen disarmed (PX4 >= 1.14): armed, it takes off
            pending, self._takeoff_on_arming = self._takeoff_on_arming, None
            if pending is None:  # AUTO.TAKEOFF chosen, no NAV_TAKEOFF: PX4's default height
                alt = self.params["MIS_TAKEOFF_ALT"]
                pending = alt, ((6, default_takeoff_text(alt)),)
            alt, notes = pending
            for severity, text in notes:  # as PX4's navigator, when the takeoff starts (real SIH: at arming)
                self.say(severity, text)
            self._start_takeoff(alt)
        return ACCEPTED

    def disarm(self, force: bool, why: str = "commanded") -> int:
        if not self.armed:
            return ACCEPTED
        if not force and not self.on_ground:
            return TEMPORARILY_REJECTED
        self.armed = False
        self._event(f"disarmed ({why})")
        if self.personality.is_px4 and self.after_disarm.name != self.mode.name:
            self._enter(self.after_disarm, "disarmed: the user's mode")
        return ACCEPTED

    def takeoff(self, altitude_m: float | None, notes: tuple[tuple[int, str], ...] = ()) -> int:
        """NAV_TAKEOFF: ``altitude_m`` above home (None: the personality's default). PX4 flies the altitude
        as given (``handlers`` applied PX4's rules: AMSL, default, never down); ArduPilot's default replaces
        anything below 0.5 m. ``notes``: (severity, STATUSTEXT) said when the takeoff starts, accepted."""
        if (not self.armed and not self.takes_any_mode_now) or self.crashed:
            return TEMPORARILY_REJECTED
        if self.personality.is_px4:
            alt = self.params["MIS_TAKEOFF_ALT"] if altitude_m is None or not math.isfinite(altitude_m) else altitude_m
        else:
            usable = altitude_m is not None and math.isfinite(altitude_m) and altitude_m >= 0.5
            alt = altitude_m if usable else 2.5  # type: ignore[assignment]
        if self.personality.is_px4:
            self._choose(self.personality.by_name("AUTO.TAKEOFF"), "takeoff")  # a command is the user's choice
            if not self.armed:  # PX4 >= 1.14: the takeoff waits for arming (real SIH: ACCEPTED, then climbed)
                self._takeoff_on_arming = alt, notes
                return ACCEPTED
        elif self.mode.behaviour != Behaviour.OFFBOARD:
            return TEMPORARILY_REJECTED  # ArduPilot takes off only in GUIDED
        else:
            self.activity = Behaviour.TAKEOFF
            self._event("takeoff (GUIDED)")
        for severity, text in notes:
            self.say(severity, text)
        self._start_takeoff(alt)
        return ACCEPTED

    def _start_takeoff(self, alt: float) -> None:
        st = self.state
        self._takeoff_alt = self.ground_z + alt
        self.hold_ref = Reference(st.x, st.y, st.z, psi=st.psi)
        if self.personality.is_px4:
            zero_thrust_vz = -self.gravity / max(self.position.kv[2], 0.01)  # TakeoffHandling's ramp start
            self._px4_climb = Px4Takeoff(TakeoffLimits.from_params(self.params), self._takeoff_alt, st.z, st.vz,
                                         self.on_ground, self.t, self.armed_at, zero_thrust_vz,
                                         self.profile.controllers.pid.position.velocity_max_up_mps)

    def land(self) -> int:
        if self.crashed:
            return TEMPORARILY_REJECTED
        self._choose(self.personality.by_name(self.personality.land_mode), "land")  # a command is the user's choice
        return ACCEPTED

    def inject_failure(self, unit: int, kind: int, instance: int) -> int:
        """MAV_CMD_INJECT_FAILURE: PX4 gates it with SYS_FAILURE_EN; SYSTEM_MOTOR (101) only here."""
        if self.personality.is_px4 and self.params["SYS_FAILURE_EN"] < 0.5:
            return DENIED
        if unit != 101 or not 0 <= instance <= 4:
            return UNSUPPORTED
        motors = range(1, 5) if instance == 0 else (instance,)
        names = {1: "off", 2: "stuck", 4: "wrong"}
        if kind == 0:
            for m in motors:
                self.motor_fault.pop(m, None)
                self._stuck.pop(m, None)
        elif kind in names:
            thrusts = self.mixer.allocate(self.u)
            for m in motors:
                self.motor_fault[m] = names[kind]
                self._stuck[m] = thrusts[m - 1]
        else:
            return UNSUPPORTED
        self.counters.failures_injected += 1
        self._event(f"inject failure motor {instance or 'all'} type {kind}")
        return ACCEPTED

    # --- setpoints -----------------------------------------------------------------------

    def offer_setpoint(self, sp: Setpoint) -> None:
        """A valid setpoint arrived: proof of life; it flies only in OFFBOARD/GUIDED."""
        now = self.t
        if self._stream_start is None or self.setpoint_t is None or now - self.setpoint_t > OFFBOARD_MAX_GAP_S:
            self._stream_start = now
        self.setpoint = sp
        self.setpoint_t = now
        self.counters.setpoints += 1
        if sp is not None and sp.kind == "torque":
            self._mix_now(sp)

    def _mix_now(self, sp: Setpoint) -> None:
        """PX4 1.13 mixes SET_ACTUATOR_CONTROL_TARGET as it arrives (the receiver publishes
        ``actuator_controls_0``, which drives the mixer), not at its attitude loop's next tick, so the
        rotors take it now. Attitude and rate setpoints still wait for the inner loop, as on PX4."""
        if self.armed and self.activity == Behaviour.OFFBOARD:
            self.u = self._mix_faults(self._fly_setpoint(self.t, self.state, sp))

    # --- one inner-loop tick -------------------------------------------------------------

    def tick(self) -> None:
        """Timers, failsafes and the control law, at the inner-loop rate; sets ``self.u``."""
        self.state = st = self.plant.measured_state()
        self._timeline()
        self._failsafes()
        self._landed_logic()
        if not self.armed:
            self.u = ControlInput()
            self._tick += 1
            return
        if self.on_ground:
            self.inner.reset()  # PX4 resets its integrators while landed
        self.u = self._mix_faults(self._control(st))
        self._tick += 1

    def _timeline(self) -> None:
        ps = self.scenario.pilot_switch
        ts = self.scenario_time()
        if ps is not None and not self._pilot_switch_done and ts is not None and ts >= ps.t_s:
            self._pilot_switch_done = True
            self.pilot_override = True
            name = ps.mode if self.personality.is_px4 else {"POSCTL": "LOITER", "ALTCTL": "ALT_HOLD",
                                                             "AUTO.LOITER": "LOITER", "AUTO.LAND": "LAND"}.get(
                                                                 ps.mode, "STABILIZE")
            self._choose(self.personality.by_name(name), "pilot RC switch")

    def _failsafes(self) -> None:
        now = self.t
        self._watch_companion()
        in_offboard = self.mode.behaviour == Behaviour.OFFBOARD and self.activity == Behaviour.OFFBOARD
        # PX4 >= 1.14 fails safe only armed: disarmed, SIH stayed in OFFBOARD with no stream
        if in_offboard and self.personality.is_px4 and (self.armed or not self.px4_user_mode_intention):
            last = self.setpoint_t
            stale = last is None or now - last > self.params["COM_OF_LOSS_T"]
            if stale and not self._offboard_lost:
                self._offboard_loss()
            self._offboard_lost = stale
        if self.armed and not self.ever_airborne:
            limit = self.params["COM_DISARM_PRFLT"] if self.personality.is_px4 else 15.0
            if limit > 0 and now - self.armed_at > limit:
                self.disarm(True, "no takeoff")
        st = self.state
        limit_r, limit_p = ((math.radians(self.params["FD_FAIL_R"]), math.radians(self.params["FD_FAIL_P"]))
                            if self.personality.is_px4 else (math.radians(60.0), math.radians(60.0)))
        if self.armed and not self.on_ground and (abs(st.phi) > limit_r or abs(st.theta) > limit_p):
            if self._tip_since is None:
                self._tip_since = now
            elif now - self._tip_since >= TIP_TIME_S:
                self._crash("attitude failure (tipped over)")
        else:
            self._tip_since = None

    def _offboard_loss(self) -> None:
        """PX4's offboard-loss failsafe, once per loss (``px4_offboard_loss_action``). With no action PX4 stays
        in OFFBOARD and the bridge flies the last setpoint on (real SIH, bench parameters, 10 s after the node was
        killed: from 0.1 m higher and 1.7 m away to 3.1 m lower and 10.2 m away; README "A node that dies")."""
        self.counters.failsafes += 1
        action = px4_offboard_loss_action(int(self.params["COM_OBL_RC_ACT"]), int(self.params["NAV_RCL_ACT"]),
                                          self.rc_present)
        if action is None:
            self._event("offboard loss: no failsafe action (NAV_RCL_ACT 0, no RC), staying in OFFBOARD")
            return
        self.say(2, "Failsafe activated")  # MAV_SEVERITY_CRITICAL, as PX4's
        if action == "terminate":
            self._crash("flight termination (offboard loss)")
        elif action == "disarm":
            self.disarm(True, "offboard loss")
            self._enter(self.personality.by_name("AUTO.LOITER"), "offboard loss: disarm")
        else:
            self._enter(self.personality.by_name(action), "offboard loss")

    def _crash(self, why: str) -> None:
        if not self.crashed:
            self.crashed = True
            self.counters.crashes += 1
            self._event(f"crash: {why}")
        if self.armed:
            self.disarm(True, "crash")

    def _landed_logic(self) -> None:
        now = self.t
        if self.on_ground and abs(self.state.vz) < LANDED_SPEED_MPS:
            if self.landed_since is None:
                self.landed_since = now
        else:
            self.landed_since = None
            if not self.on_ground:
                self.ever_airborne = True
        if self.armed and self.ever_airborne and self.landed_since is not None:
            delay = self.params["COM_DISARM_LAND"] if self.personality.is_px4 else self.params["DISARM_DELAY"]
            if delay >= 0 and now - self.landed_since >= delay:
                self.disarm(True, "landed")

    def landed_state(self) -> int:
        if self.on_ground:
            return ON_GROUND
        if self.activity == Behaviour.TAKEOFF:
            return TAKEOFF
        if self.activity == Behaviour.LAND:
            return LANDING
        return IN_AIR

    # --- control laws --------------------------------------------------------------------

    def _control(self, st: VehicleState) -> ControlInput:
        t = self.t
        b = self.activity
        sp = self.setpoint
        if b == Behaviour.OFFBOARD:
            if sp is not None and self._offboard_fresh():
                self._stale_hold = False
                if self.mode.name != self.personality.companion_mode:  # ArduPilot GUIDED flying a setpoint
                    self._start_scenario_clock("first setpoint flown in GUIDED")
                return self._fly_setpoint(t, st, sp)
            if sp is not None and not self._stale_hold:  # ArduPilot: level out and hold where it is
                self._stale_hold = True
                self.hold_ref = Reference(st.x, st.y, st.z, psi=st.psi)
            # ArduPilot levels out (its altitude held) once a setpoint times out and in GUIDED_NOGPS before one;
            # in GUIDED after its takeoff, before any setpoint, ArduCopter's takeoff controller keeps running
            # (ModeGuided::takeoff_run: the altitude, no horizontal velocity), so the vehicle holds in the wind.
            companion = self.mode.name == self.personality.companion_mode
            level = not self.personality.is_px4 and (sp is not None or companion)
            return self._fly_position(t, st, self.hold_ref, level=level)
        if b == Behaviour.TAKEOFF:
            return self._fly_takeoff(t, st)
        if b == Behaviour.LAND:
            return self._fly_land(t, st)
        if b == Behaviour.RETURN:
            return self._fly_return(t, st)
        if b == Behaviour.ALTITUDE:
            ref = Reference(st.x, st.y, self.hold_ref.z, psi=self.hold_ref.psi)
            return self._fly_position(t, st, ref, level=True)
        if b == Behaviour.MANUAL:
            target = AttitudeTarget(self.hover_thrust * self.full_thrust_n, 0.0, 0.0, self.hold_ref.psi)
            return self._fly_attitude(t, st, target)
        return self._fly_hold(t, st)

    def _offboard_fresh(self) -> bool:
        """ArduPilot holds level after GUID_TIMEOUT; PX4's loss is handled as a mode change."""
        if self.personality.is_px4:
            return True
        return self.setpoint_t is not None and self.t - self.setpoint_t <= self.params["GUID_TIMEOUT"]

    def _fly_attitude(self, t: float, st: VehicleState, target: AttitudeTarget) -> ControlInput:
        tq = self.inner.update(t, st, target)
        return ControlInput(target.thrust_n, tq.roll, tq.pitch, tq.yaw)

    def _ardupilot_accel_max(self) -> tuple[float, float, float]:
        """ATC_ACCEL_R/P/Y_MAX in rad/s^2 (0: not limited)."""
        r, p, y = (math.radians(self.params[name] / 100.0)
                   for name in ("ATC_ACCEL_R_MAX", "ATC_ACCEL_P_MAX", "ATC_ACCEL_Y_MAX"))
        return r, p, y

    def _fly_shaped(self, t: float, st: VehicleState, target: AttitudeTarget) -> ControlInput:
        """A companion's attitude target through the autopilot's own response to it (``attitude_shaping``)."""
        if self.shaping is None:
            return self._fly_attitude(t, st, target)
        if isinstance(self.shaping, Px4Response):
            tq = self.shaping.torques(t, st, target, self.inner)
        else:
            tq = self.shaping.torques(t, st, target, self.inner, self.profile.vehicle.inertia_kgm2,
                                      self.params["ATC_INPUT_TC"], self._ardupilot_accel_max())
        return ControlInput(target.thrust_n, tq.roll, tq.pitch, tq.yaw)

    def _fly_position(self, t: float, st: VehicleState, ref: Reference, level: bool = False) -> ControlInput:
        if self._tick % self._position_every == 0:
            target = self.position.update(t, st, ref)
            if level:
                target = AttitudeTarget(target.thrust_n, 0.0, 0.0, ref.psi)
            self._target = target
        return self._fly_attitude(t, st, self._target)

    def _fly_px4_takeoff(self, t: float, st: VehicleState, climb: Px4Takeoff) -> ControlInput:
        """``px4_takeoff``: the climb on velocity, then Hold where its braking ends."""
        ref = self.hold_ref
        if climb.reached(st.z):
            if self.after_disarm.behaviour == Behaviour.TAKEOFF:
                self.after_disarm = self.personality.by_name("AUTO.LOITER")
            self._enter(self.personality.by_name("AUTO.LOITER"), "takeoff complete")
            climb.brake()
            self._px4_climb, self._px4_braking = None, climb
            return self._fly_hold(t, st)
        if climb.spooling(t):
            self.position.reset_integral()
        self.position.vmax_up = climb.up_limit(t)
        z, vz, az = climb.step(1.0 / self.inner_hz, st.z)
        self.hold_ref = Reference(ref.x, ref.y, z, vz=vz, az=0.0 if climb.ramping(t) else az, psi=ref.psi)
        return self._fly_position(t, st, self.hold_ref)

    def _fly_hold(self, t: float, st: VehicleState) -> ControlInput:
        """A position hold. PX4's Hold flies to its stop point (``px4_hold``) and, after its takeoff, first
        brakes the climb (``px4_takeoff``); each on its own axes."""
        dt = 1.0 / self.inner_hz
        ref = self.hold_ref
        if self._px4_approach is not None:
            flown, arrived = self._px4_approach.step(dt)
            ref = Reference(flown.x, flown.y, ref.z, flown.vx, flown.vy, ref.vz, flown.ax, flown.ay, ref.az,
                            psi=ref.psi)
            if arrived:
                self._px4_approach = None
        if self._px4_braking is not None:
            z, vz, az, stopped = self._px4_braking.braking_step(dt)
            ref = Reference(ref.x, ref.y, z, ref.vx, ref.vy, 0.0 if stopped else vz, ref.ax, ref.ay,
                            0.0 if stopped else az, psi=ref.psi)
            if stopped:
                self._px4_braking = None
        self.hold_ref = ref
        return self._fly_position(t, st, ref)

    def _fly_takeoff(self, t: float, st: VehicleState) -> ControlInput:
        if self._px4_climb is not None:
            return self._fly_px4_takeoff(t, st, self._px4_climb)
        speed = 2.5  # ArduCopter: WPNAV_SPEED_UP
        ref = self.hold_ref
        z = min(ref.z + speed / self.inner_hz, self._takeoff_alt)
        vz = speed if z < self._takeoff_alt else 0.0
        self.hold_ref = Reference(ref.x, ref.y, z, vz=vz, psi=ref.psi)
        if abs(st.z - self._takeoff_alt) < TAKEOFF_DONE_M:
            self.activity = Behaviour.OFFBOARD
            self._event("takeoff complete (GUIDED)")
            self.hold_ref = Reference(ref.x, ref.y, self._takeoff_alt, psi=ref.psi)  # hold the takeoff altitude
        return self._fly_position(t, st, self.hold_ref)

    # --- Return (PX4: navigator/rtl.cpp computeReturnAltitude, rtl_direct.cpp) ---------------

    def _return_altitude(self, st: VehicleState) -> float:
        """PX4's return altitude above home for a multicopter: RTL_RETURN_ALT, lowered near home by the cone
        (RTL_CONE_ANG, RTL_MIN_DIST, twice the distance inside NAV_ACC_RAD), never below where it is."""
        p = self.params
        above = st.z - self.ground_z
        top = p["RTL_RETURN_ALT"]
        if p["RTL_CONE_ANG"] <= 0:
            return max(above, top)
        dist = math.hypot(st.x - self.home[0], st.y - self.home[1])
        if dist <= p["NAV_ACC_RAD"]:
            alt = 2.0 * dist
        else:
            alt = top
            if dist <= p["RTL_MIN_DIST"]:
                half_angle = math.radians(clamp(p["RTL_CONE_ANG"], 1.0, 89.0))
                alt = min(dist / math.tan(half_angle), alt)
            alt = max(alt, 2.0 * p["NAV_ACC_RAD"])
        return above if alt < above else min(alt, top)

    def _start_return(self, st: VehicleState) -> None:
        """Return. PX4: climb where it is to the return altitude, fly home at it, descend to RTL_DESCEND_ALT,
        wait RTL_LAND_DELAY, land; all in AUTO.RTL (disarmed on the ground by COM_DISARM_LAND). Landed: stay.
        ArduPilot: home at the current altitude (at least 2 m), then LAND."""
        if not self.personality.is_px4:
            self.hold_ref = Reference(self.home[0], self.home[1], max(st.z, self.ground_z + 2.0), psi=st.psi)
            return
        self.hold_ref = Reference(st.x, st.y, st.z, psi=st.psi)
        if self.on_ground:
            self._rtl_phase = "idle"
            return
        self._rtl_alt = self._return_altitude(st)
        self._rtl_phase = "climb" if st.z - self.ground_z < self._rtl_alt - RTL_ALT_ACCEPT_M else "move"
        home_amsl = HOME_ALT_M + self.ground_z
        self.say(6, f"RTL: start return at {math.ceil(home_amsl + self._rtl_alt)} m "
                    f"({math.ceil(self._rtl_alt)} m above destination)")

    def _fly_return(self, t: float, st: VehicleState) -> ControlInput:
        hx, hy = self.home[0], self.home[1]
        if not self.personality.is_px4:
            if math.hypot(st.x - hx, st.y - hy) < RTL_HOME_REACHED_M:
                self._enter(self.personality.by_name(self.personality.land_mode), "home reached")
            return self._fly_position(t, st, self.hold_ref)
        top = self.ground_z + self._rtl_alt
        loiter = self.ground_z + min(self.params["RTL_DESCEND_ALT"], self._rtl_alt)
        phase = self._rtl_phase
        if phase == "climb":
            self.hold_ref = Reference(self.hold_ref.x, self.hold_ref.y, top, psi=self.hold_ref.psi)
            if abs(st.z - top) < RTL_ALT_ACCEPT_M:
                phase = "move"
        if phase == "move":
            self.hold_ref = Reference(hx, hy, top, psi=self.hold_ref.psi)
            if math.hypot(st.x - hx, st.y - hy) < RTL_HOME_REACHED_M:
                phase = "descend"
        if phase == "descend":
            self.hold_ref = Reference(hx, hy, min(top, loiter), psi=self.hold_ref.psi)
            if st.z - loiter < RTL_ALT_ACCEPT_M:
                phase, self._rtl_hold_since = "hold", self.t
                if self.params["RTL_LAND_DELAY"] < 0:
                    self.say(6, "RTL: completed, loitering")
        if phase == "hold" and self.params["RTL_LAND_DELAY"] >= 0 \
                and self.t - self._rtl_hold_since >= self.params["RTL_LAND_DELAY"]:
            phase = "land"
            self.activity = Behaviour.LAND  # the mode stays AUTO.RTL; the vehicle lands as in AUTO.LAND
            self.hold_ref = Reference(hx, hy, st.z, psi=self.hold_ref.psi)
            self.say(6, "RTL: land at destination")
            self._event("return: landing")
        if phase != self._rtl_phase:
            self._event(f"return: {phase}")
            self._rtl_phase = phase
        if phase == "land":
            return self._fly_land(t, st)
        return self._fly_position(t, st, self.hold_ref)

    def _fly_land(self, t: float, st: VehicleState) -> ControlInput:
        speed = self.params["MPC_LAND_SPEED"] if self.personality.is_px4 else self.params["LAND_SPEED"] / 100.0
        ref = self.hold_ref
        z = max(st.z - 1.0, ref.z - speed / self.inner_hz) if not self.on_ground else ref.z
        self.hold_ref = Reference(ref.x, ref.y, z, vz=-speed, psi=ref.psi)
        return self._fly_position(t, st, self.hold_ref)

    def _fly_setpoint(self, t: float, st: VehicleState, sp: Setpoint) -> ControlInput:
        full = self.full_thrust_n
        if sp.kind == "attitude":
            thrust = clamp(sp.thrust, 0.0, 1.0)
            if not self.personality.is_px4 and self.params["ATC_ANGLE_BOOST"]:
                thrust = min(angle_boost(thrust, st.phi, st.theta), 1.0)  # the measured lean, as ArduCopter
            return self._fly_shaped(t, st, AttitudeTarget(thrust * full, sp.roll, sp.pitch, sp.yaw))
        if sp.kind == "climb":
            return self._fly_shaped(t, st, AttitudeTarget(self._climb_thrust(st, sp), sp.roll, sp.pitch, sp.yaw))
        if sp.kind == "rates":
            if isinstance(self.shaping, ArduPilotShaping):  # ArduCopter slews rate setpoints; PX4 does not
                tq = self.shaping.rate_torques(t, st, sp.rates, self.inner, self.profile.vehicle.inertia_kgm2,
                                               self._ardupilot_accel_max())
            elif isinstance(self.shaping, Px4Response):  # SIH's rate loop takes them later (attitude_shaping.py)
                tq = self.inner.update_rates(t, st, *self.shaping.delayed_rates(t, sp.rates))
            else:
                tq = self.inner.update_rates(t, st, *sp.rates)
            thrust = clamp(sp.thrust, 0.0, 1.0)
            if not self.personality.is_px4 and self.params["ATC_ANGLE_BOOST"]:
                thrust = min(angle_boost(thrust, st.phi, st.theta), 1.0)
            return ControlInput(thrust * full, tq.roll, tq.pitch, tq.yaw)
        if sp.kind == "torque":
            tx, ty, tz = self.torque_max
            r, p, y = (clamp(v, -1.0, 1.0) for v in sp.torque)
            return ControlInput(clamp(sp.thrust, 0.0, 1.0) * full, r * tx, p * ty, y * tz)
        ref = sp.reference or self.hold_ref
        hx, hy, hz = sp.hold_axes
        yaw = ref.psi
        if sp.yaw_rate is not None:
            yaw = wrap_pi(st.psi + sp.yaw_rate / self.position_hz)
        ref = Reference(st.x if hx else ref.x, st.y if hy else ref.y, st.z if hz else ref.z,
                        ref.vx, ref.vy, ref.vz, ref.ax, ref.ay, ref.az, yaw)
        return self._fly_position(t, st, ref)

    def _climb_thrust(self, st: VehicleState, sp: Setpoint) -> float:
        """ArduPilot's climb-rate reading of SET_ATTITUDE_TARGET thrust: a PI loop on vertical speed."""
        gains = self.profile.controllers.pid.position
        kp, ki = gains.velocity_p[2], gains.velocity_i[2]
        err = sp.thrust - st.vz
        self._climb_integral = clamp(self._climb_integral + ki * err / self.inner_hz, -self.gravity, self.gravity)
        accel = kp * err + self._climb_integral
        tilt = max(math.cos(st.phi) * math.cos(st.theta), 0.5)
        mass = self.position.limits.mass_kg
        return clamp(mass * (self.gravity + accel) / tilt, self.position.limits.thrust_min_n, self.full_thrust_n)

    def _mix_faults(self, u: ControlInput) -> ControlInput:
        if not self.motor_fault:
            return u
        thrusts = list(self.mixer.allocate(u))
        for motor, kind in self.motor_fault.items():
            i = motor - 1
            if kind == "off":
                thrusts[i] = 0.0
            elif kind == "stuck":
                thrusts[i] = self._stuck[motor]
            else:
                thrusts[i] *= 0.5
        return self.mixer.wrench(tuple(thrusts))  # type: ignore[arg-type]

    # --- physics -------------------------------------------------------------------------

    def advance(self, steps: int) -> None:
        """``steps`` physics steps with ``self.u`` held; the ground holds or stops the vehicle."""
        u = self.u
        if self.on_ground:
            st = self.plant.true_state()
            lift = u.thrust_n * math.cos(st.phi) * math.cos(st.theta)
            if not self.armed or lift <= self._weight():
                self.steps += steps
                self._plant_offset_steps += steps
                self._sync_origin()
                return
        self.plant.advance(u, steps)
        self.steps += steps
        st = self.plant.true_state()
        if st.z < self.ground_z and self.on_ground:  # a lift-off not yet made: rotors keep spinning up
            self.plant.rest_on_ground(self.ground_z)
        elif st.z < self.ground_z:
            self._touchdown(st)
        else:
            self.on_ground = False

    def _weight(self) -> float:
        return self.hover_thrust * self.full_thrust_n

    def _touchdown(self, st: VehicleState) -> None:
        if not self.on_ground:
            tilt = max(abs(st.phi), abs(st.theta))
            if -st.vz > CRASH_SPEED_MPS or tilt > math.radians(45.0):
                self._crash(f"hard impact ({-st.vz:.1f} m/s, tilt {math.degrees(tilt):.0f} deg)")
        self._plant_offset_steps += round(self.plant.t / self.dt)
        self.plant.reset((st.x, st.y, self.ground_z), st.psi)
        self._sync_origin()
        self.on_ground = True
