"""A pilot on the ground-station link, as a pymavlink script: arm, take off, hold, select modes.

Field mode is how the node runs on a vehicle: the pilot (here this script, on the bridge's GCS
port ``18570+N`` as a ``udpout`` peer) flies the vehicle up, holds, selects the node's mode and
later takes control back. Everything it does and sees is real MAVLink on 127.0.0.1; simulated
time comes from the messages' own ``time_boot_ms``, so it works in lockstep too.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

from pymavlink import mavutil
from pymavlink.dialects.v20 import common as mavlink

from rasmc_offboard.core import modes

WALL_TIMEOUT_S = 60.0


@dataclass
class Sample:
    t_s: float
    north: float
    east: float
    down: float


class Pilot:
    def __init__(self, instance: int, autopilot: str) -> None:
        self.autopilot = autopilot
        self.conn = mavutil.mavlink_connection(f"udpout:127.0.0.1:{18570 + instance}", source_system=255,
                                               source_component=190, dialect="common")
        self.mode = "UNKNOWN"
        self.armed = False
        self.position: Sample | None = None
        self.t_s = 0.0
        self.modes_seen: list[str] = []

    def close(self) -> None:
        self.conn.close()

    def _pump(self, timeout_s: float = 0.1) -> None:
        self.conn.mav.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
        msg = self.conn.recv_match(blocking=True, timeout=timeout_s)
        while msg is not None:
            self._seen(msg)
            msg = self.conn.recv_match(blocking=False)

    def _seen(self, msg: mavlink.MAVLink_message) -> None:
        kind = msg.get_type()
        if kind == "HEARTBEAT" and msg.get_srcComponent() == 1:
            self.mode = modes.mode_name(self.autopilot, msg.base_mode, msg.custom_mode)
            self.armed = bool(msg.base_mode & modes.MAV_MODE_FLAG_SAFETY_ARMED)
            if not self.modes_seen or self.modes_seen[-1] != self.mode:
                self.modes_seen.append(self.mode)
        elif kind == "LOCAL_POSITION_NED":
            self.t_s = msg.time_boot_ms / 1000.0
            self.position = Sample(self.t_s, msg.x, msg.y, msg.z)

    def until(self, condition, what: str, resend=None, every_s: float = 1.0) -> None:
        """Pump messages until ``condition()``; ``resend()`` every ``every_s`` of wall time meanwhile."""
        deadline = time.monotonic() + WALL_TIMEOUT_S
        last = -math.inf
        while not condition():
            if time.monotonic() > deadline:
                raise TimeoutError(f"pilot: {what} (mode {self.mode}, armed {self.armed}, at {self.position})")
            if resend is not None and time.monotonic() - last >= every_s:
                resend()
                last = time.monotonic()
            self._pump()

    def command(self, command: int, *params: float) -> None:
        p = [*params, *([0.0] * (7 - len(params)))]
        self.conn.mav.command_long_send(1, 1, command, 0, *p)

    def select(self, name: str) -> None:
        params = modes.do_set_mode_params(self.autopilot, name)
        self.until(lambda: self.mode == name, f"mode {name}", lambda: self.command(mavlink.MAV_CMD_DO_SET_MODE,
                                                                                  *params))

    def take_off_and_hold(self, height_m: float) -> Sample:
        """Connected -> (ArduPilot: GUIDED) -> armed -> take off -> hovering at ``height_m``."""
        self.until(lambda: self.position is not None and self.mode != "UNKNOWN", "telemetry")
        if self.autopilot == "ardupilot":
            self.select("GUIDED")
        self.until(lambda: self.armed, "armed", lambda: self.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1.0))
        alt = height_m if self.autopilot == "ardupilot" else math.nan  # PX4: NaN -> MIS_TAKEOFF_ALT
        self.until(lambda: self.position is not None and -self.position.down > height_m - 0.2, "takeoff",
                   lambda: self.command(mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, math.nan, math.nan, math.nan, alt),
                   every_s=5.0)
        return self.wait_sim(5.0)  # the autopilot's own takeoff overshoot settles

    def wait_sim(self, seconds: float) -> Sample:
        """Let ``seconds`` of simulated time pass; the position then."""
        t_end = self.t_s + seconds
        self.until(lambda: self.t_s >= t_end, f"{seconds} s of simulated time")
        assert self.position is not None
        return self.position

    def track(self, seconds: float) -> list[Sample]:
        """Positions over the next ``seconds`` of simulated time."""
        samples: list[Sample] = []
        t_end = self.t_s + seconds
        while self.t_s < t_end:
            self.until(lambda: self.position is not None and (not samples or self.position.t_s > samples[-1].t_s),
                       "position")
            samples.append(self.position)  # type: ignore[arg-type]
        return samples
