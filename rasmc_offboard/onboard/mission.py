"""The ``--auto`` mission: arm, take off with the autopilot's own takeoff, enter the node's mode.

Each step sends its request and is done only when the vehicle shows the result: the HEARTBEAT's
mode or armed flag, the altitude. A COMMAND_ACK proves nothing on its own (real PX4 answered one
DO_SET_MODE with ACCEPTED and then TEMPORARILY_REJECTED), so an unconfirmed step is asked again
every ``retry_s`` and fails after ``timeout_s`` with the last answer in the message. The takeoff is
the exception: once ACCEPTED it is not sent again while the climb goes on (real PX4 SIH, asked again
5 s into its 7 s climb, restarted it towards a home that had moved 0.8 m and stopped low).

The steps are evaluated on the control ticks with the telemetry's own time, so in lockstep every
request lands on the same tick run after run and a flight repeats exactly.

Sequences (``start_height_m``: the scenario's start above the ground):

- PX4: arm -> [home position -> NAV_TAKEOFF to the start height, done in Hold at that height]
  -> proof of life -> OFFBOARD.
- ArduPilot: [GUIDED -> arm -> NAV_TAKEOFF, done at the height] -> GUIDED_NOGPS [-> arm].
  ArduCopter takes off only in GUIDED and obeys attitude setpoints there too, so the node sends
  none until GUIDED_NOGPS shows.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from pymavlink.dialects.v20 import common as mavlink

from rasmc_offboard.core import modes
from rasmc_offboard.core.types import VehicleState
from rasmc_offboard.onboard.autopilot_client import AutopilotClient
from rasmc_offboard.onboard.flight_log import FlightLog
from rasmc_offboard.onboard.telemetry import TelemetryFilter

TAKEOFF_MIN_HEIGHT_M = 0.3  # a scenario starting lower than this starts on the ground
TAKEOFF_TOLERANCE_M = 0.25  # takeoff done within this of the start height ...
TAKEOFF_SETTLED_MPS = 0.3  # ... and climbing slower than this
PX4_TAKEOFF_TOLERANCE_M = 1.0
TAKEOFF_SETTLE_S = 1.0  # ... for this long
PROOF_OF_LIFE_S = 0.5  # PX4 accepts OFFBOARD while the last setpoint is younger than COM_OF_LOSS_T
# The first request waits for a vehicle that is up but not yet ready (ArduCopter refuses GUIDED and
# arming until its EKF uses GPS, about 40 s after boot on real SITL).
FIRST_STEP_TIMEOUT_S = 90.0


@dataclass
class Step:
    name: str
    send: Callable[[], None]  # (re)send the request
    done: Callable[[], bool]
    timeout_s: float = 5.0
    retry_s: float = 1.0
    command: int | None = None  # whose last COMMAND_ACK a failure quotes
    settle_s: float = 0.0  # ``done`` must hold this long without a break (a takeoff's overshoot passes)
    shows: Callable[[], str] | None = None  # what the vehicle showed, for a failure message
    # Re-send even after ``command`` was ACCEPTED: a mode change PX4 accepts can still be refused later,
    # but a takeoff sent again mid-climb restarts it (on real PX4, at a new altitude).
    resend_accepted: bool = True


class Mission:
    """A list of steps run one after the other on ticks; ``failure`` says why one timed out."""

    def __init__(self, steps: list[Step]) -> None:
        if steps:
            steps[0].timeout_s = max(steps[0].timeout_s, FIRST_STEP_TIMEOUT_S)
        self.steps = steps
        self.index = 0
        self.started_s: float | None = None
        self.sent_s: float | None = None
        self.done_since_s: float | None = None
        self.failure: str | None = None
        self.texts_at_start = 0  # the autopilot's STATUSTEXT count when the current step was first sent
        self.completed: list[tuple[str, float]] = []  # (step, telemetry time it was confirmed)

    @property
    def finished(self) -> bool:
        return self.index >= len(self.steps) or self.failure is not None

    @property
    def current(self) -> str | None:
        return None if self.finished else self.steps[self.index].name

    def tick(self, now_s: float, client: AutopilotClient) -> str | None:
        """Advance at telemetry time ``now_s``; the name of the step confirmed at this tick, if any."""
        if self.finished:
            return None
        step = self.steps[self.index]
        if self.started_s is None:
            self.started_s = self.sent_s = now_s
            self.texts_at_start = client.status.texts_seen
            if step.command is not None:
                client.status.last_ack.pop(step.command, None)  # only this step's answers count
            step.send()
            return None
        if step.done():
            if self.done_since_s is None:
                self.done_since_s = now_s
            if now_s - self.done_since_s >= step.settle_s:
                self.completed.append((step.name, now_s))
                self.index += 1
                self.started_s = self.sent_s = self.done_since_s = None
                return step.name
            return None
        self.done_since_s = None
        if now_s - self.started_s >= step.timeout_s:
            answer = f" (last COMMAND_ACK: {client.last_ack_name(step.command)})" if step.command is not None else ""
            shown = f"; {step.shows()}" if step.shows is not None else ""
            why = client.status.said_since(self.texts_at_start)
            self.failure = f"{step.name}: not confirmed within {step.timeout_s:g} s{answer}{shown}{why}"
        elif self.sent_s is not None and now_s - self.sent_s >= step.retry_s and not self._accepted(step, client):
            self.sent_s = now_s
            step.send()
        return None

    @staticmethod
    def _accepted(step: Step, client: AutopilotClient) -> bool:
        return not step.resend_accepted and step.command is not None \
            and client.status.last_ack.get(step.command) == mavlink.MAV_RESULT_ACCEPTED


def mode_step(client: AutopilotClient, name: str, timeout_s: float = 5.0) -> Step:
    return Step(f"mode {name}", lambda: client.set_mode(name), lambda: client.status.mode == name,
                timeout_s=timeout_s, command=mavlink.MAV_CMD_DO_SET_MODE)


def arm_step(client: AutopilotClient) -> Step:
    return Step("arm", lambda: client.send_command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1.0),
                lambda: client.status.armed, command=mavlink.MAV_CMD_COMPONENT_ARM_DISARM)


def auto_mission(client: AutopilotClient, autopilot: str, start_height_m: float,
                 height_above_ground: Callable[[], float | None], climb_rate: Callable[[], float | None],
                 streamed_s: Callable[[], float]) -> Mission:
    """The steps for ``autopilot`` to reach the scenario's start and hand control to the node.

    ``height_above_ground``/``climb_rate``: the vehicle's, from telemetry (None while unknown);
    ``streamed_s``: how long the node's setpoint stream has run without a gap (PX4's proof of life).
    """
    takeoff = start_height_m >= TAKEOFF_MIN_HEIGHT_M
    node_mode = modes.offboard_mode(autopilot)

    def at_height() -> bool:
        h, vz = height_above_ground(), climb_rate()
        return h is not None and vz is not None and abs(h - start_height_m) <= TAKEOFF_TOLERANCE_M \
            and abs(vz) <= TAKEOFF_SETTLED_MPS

    asked: list[float] = []  # the altitude of the first send, kept for any retry

    def send_takeoff() -> None:
        """PX4 reads param7 as AMSL: home's altitude at the first send plus the start height. Real SIH
        moved its HOME_POSITION by up to 1.1 m during one climb; a retry asks for the same altitude."""
        if not asked:
            home = client.status.home_altitude_m
            asked.append(start_height_m if autopilot != "px4" else
                         home + start_height_m if home is not None else float("nan"))
        client.send_command(mavlink.MAV_CMD_NAV_TAKEOFF, 0.0, 0.0, 0.0, float("nan"), float("nan"),
                            float("nan"), asked[0])
        client.set_off.add(modes.takeoff_shows(autopilot))

    seen: set[str] = set()

    def px4_takeoff_done() -> bool:
        """PX4 says so (AUTO.TAKEOFF, then Hold), and the vehicle climbed: PX4 ends its takeoff at the
        AMSL altitude asked for, but its local height drifts on the ground (about 1 m in 30 s on SIH, and
        the ground is measured before arming) and its Hold wanders (0.6 m, with +-0.3 m/s), so the height
        is only checked from below and the climb rate not at all. The node's reference starts at the
        start height above that ground whatever the takeoff reached."""
        seen.add(client.status.mode)
        h = height_above_ground()
        return modes.takeoff_shows("px4") in seen and client.status.mode == modes.hold_mode("px4") and h is not None \
            and h >= start_height_m - PX4_TAKEOFF_TOLERANCE_M

    def height_shown() -> str:
        h = height_above_ground()
        return f"mode {client.status.mode}, " + ("height unknown" if h is None else f"{h:.2f} m above the ground")

    takeoff_step = Step(f"takeoff to {start_height_m:g} m", send_takeoff,
                        at_height if autopilot != "px4" else px4_takeoff_done,
                        timeout_s=30.0, retry_s=5.0, command=mavlink.MAV_CMD_NAV_TAKEOFF, settle_s=TAKEOFF_SETTLE_S,
                        shows=height_shown, resend_accepted=False)
    if autopilot == "px4":
        steps = [arm_step(client)]
        if takeoff:
            steps += [Step("home position", lambda: client.request_message(mavlink.MAVLINK_MSG_ID_HOME_POSITION),
                           lambda: client.status.home_altitude_m is not None), takeoff_step]
        steps += [Step("proof of life", lambda: None, lambda: streamed_s() >= PROOF_OF_LIFE_S),
                  mode_step(client, node_mode)]
        return Mission(steps)
    if takeoff:
        return Mission([mode_step(client, modes.takeoff_mode(autopilot) or node_mode), arm_step(client), takeoff_step,
                        mode_step(client, node_mode)])
    return Mission([mode_step(client, node_mode), arm_step(client)])


class AutoTakeoff:
    """``--auto`` before control: the mission built once the vehicle is healthy, run on ticks.

    ``streamed_s``: how long the node's setpoint stream has run without a gap (PX4's proof of life).
    """

    def __init__(self, client: AutopilotClient, autopilot: str, start_height_m: float, telemetry: TelemetryFilter,
                 streamed_s: Callable[[], float], log: FlightLog) -> None:
        self.client, self.autopilot, self.start_height_m = client, autopilot, start_height_m
        self.telemetry, self.streamed_s, self.log = telemetry, streamed_s, log
        self.mission: Mission | None = None
        self.ground_z: float | None = None  # local z on the ground before arming

    @property
    def done(self) -> bool:
        return self.mission is not None and self.mission.finished and self.mission.failure is None

    @property
    def taking_off(self) -> bool:
        """A takeoff under way leaves the ground any moment (a hand-back then holds, never disarms)."""
        m = self.mission
        return m is not None and not m.finished and (m.current or "").startswith("takeoff")

    @property
    def autopilot_flies(self) -> bool:
        """Before the step that asks for the node's mode: the autopilot flies itself, the node only watches."""
        m = self.mission
        if m is None:
            return True
        node_step = f"mode {modes.offboard_mode(self.autopilot)}"
        asks_at = max((i for i, step in enumerate(m.steps) if step.name == node_step), default=0)
        return not m.finished and m.index < asks_at

    def tick(self, time_boot_ms: int, state: VehicleState) -> str | None:
        """Advance at this tick; why the mission cannot go on, if it cannot."""
        status = self.client.status
        if self.mission is None:
            if status.airborne:
                return (f"--auto starts on the ground, but the vehicle is armed and in the air (mode {status.mode}); "
                        f"land it first, or fly without --auto and select {modes.offboard_mode(self.autopilot)}")
            self.mission = self._build()
        if not status.armed:
            self.ground_z = state.z  # where "the ground" is for the takeoff height
        confirmed = self.mission.tick(time_boot_ms / 1000.0, self.client)
        if confirmed is not None:
            self.log.event("mission_step", None, step=confirmed, mode=status.mode, armed=status.armed, z=state.z)
        return self.mission.failure

    def _build(self) -> Mission:
        def height() -> float | None:
            st = self.telemetry.state()
            return None if st is None or self.ground_z is None else st.z - self.ground_z

        def climb() -> float | None:
            st = self.telemetry.state()
            return None if st is None else st.vz

        mission = auto_mission(self.client, self.autopilot, self.start_height_m, height, climb, self.streamed_s)
        self.log.event("mission", None, steps=[step.name for step in mission.steps], start_height_m=self.start_height_m)
        return mission
