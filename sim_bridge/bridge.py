"""The bridge's main loop: physics, the autopilot's ticks, telemetry, and the clock that paces them.

Time is counted in physics steps. The loop jumps from event to event (an inner-loop tick,
a telemetry message due, a lockstep tick, a delayed frame due for release) and advances the
plant over the steps in between with the command held, so a 1 kHz plant with 250 Hz control
costs one plant call per event, not one per step.

Three clocks (``BridgeOptions.time_mode``): ``realtime`` paces simulated time to the wall
clock, ``speed`` to a multiple of it, ``lockstep`` to the attached client's answers (see
``lockstep.py``; before a client attaches time stands still, after it detaches the bridge
runs in real time). Incoming packets are read while the loop waits for the wall clock, or,
in lockstep, while it waits for an answer.
"""

from __future__ import annotations

import math
import select
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from rasmc_offboard.core.config import InputError
from rasmc_offboard.core.profile import load_profile
from rasmc_offboard.core.scenario import Initial, Scenario, Trajectory, load_scenario
from sim_bridge.autopilot import Autopilot
from sim_bridge.endpoint import Endpoint
from sim_bridge.handlers import Handlers
from sim_bridge.link_faults import LinkFaults
from sim_bridge.lockstep import DEFAULT_TIMEOUT_S, TICK_MSG_IDS, Lockstep
from sim_bridge.modes import PERSONALITIES
from sim_bridge.params import ParamError
from sim_bridge.plant import make_plant
from sim_bridge.response_time import ResponseTimer
from sim_bridge.telemetry import GCS_RATES, ONBOARD_RATES, Streams, Telemetry, statustext_messages

# Without --config: the plant's profile, with limits for the simulated autopilot (paper.yaml has none).
DEFAULT_PROFILE = {"paper": "paper_limited"}
HEARTBEAT_ID = 0
INNER_HZ_MIN = 250.0  # the floor for the inner loop; PX4 SITL runs its rate loop at 250 Hz
RESYNC_S = 0.25  # further behind the wall clock than this, pacing gives up catching up
POLL_MAX_S = 0.05
GCS_PORT = 14550
# Lockstep before the first attach: simulated time stands still and heartbeats go by the wall clock,
# often enough that a client which binds its port just after the bridge started finds it at once.
IDLE_HEARTBEAT_S = 0.1


@dataclass
class BridgeOptions:
    plant: str = "paper"
    scenario: str | None = None
    config: str | None = None
    instance: int = 0
    autopilot: str = "px4"
    time_mode: str = "realtime"  # realtime | lockstep | speed
    speed: float = 1.0  # speed mode: simulated seconds per wall second (inf: as fast as possible)
    lockstep_timeout_s: float = DEFAULT_TIMEOUT_S
    status_json: Path | None = None
    gcs: bool = True
    px4_version: tuple[int, int] = (1, 14)  # what AUTOPILOT_VERSION says; <= 1.13 acts on actuator setpoints
    params: tuple[tuple[str, float], ...] = ()  # boot values, like a SITL .parm file
    gcs_port: int = GCS_PORT  # where the GCS link sends (QGroundControl and MAVProxy listen on 14550)
    bind: str = "127.0.0.1"  # the address both links bind; anything else lets other hosts in


def empty_scenario() -> Scenario:
    """No scenario given: a clean vehicle at the origin facing north (PX4 yaw 0, as PX4 SITL boots)."""
    return Scenario(name="none", duration_s=3600.0, trajectory=Trajectory(kind="hover"),
                    initial=Initial(yaw_rad=math.pi / 2))


def api_ports(instance: int) -> tuple[int, int]:
    """(bound, sent to) of the API link, as PX4 SITL: 14580+i and 14540+i."""
    return 14580 + instance, 14540 + instance


def gcs_ports(instance: int, gcs_port: int = GCS_PORT) -> tuple[int, int]:
    """(bound, sent to) of the GCS link, as PX4 SITL: 18570+i and the ground station's port."""
    return 18570 + instance, gcs_port


class Bridge:
    def __init__(self, opts: BridgeOptions) -> None:
        self.opts = opts
        profile = load_profile(opts.config or DEFAULT_PROFILE.get(opts.plant, opts.plant))
        scenario = load_scenario(opts.scenario) if opts.scenario else empty_scenario()
        self.scenario = scenario
        plant = make_plant(opts.plant, profile, scenario)
        self.dt = dt = plant.dt
        self.inner_steps = max(1, int(1.0 / (INNER_HZ_MIN * dt) + 1e-9))
        self.ap = Autopilot(plant, opts.plant, profile, scenario, PERSONALITIES[opts.autopilot],
                            1.0 / (self.inner_steps * dt), opts.px4_version)
        for name, value in opts.params:
            try:
                self.ap.params.set(name, value)
            except ParamError as exc:
                raise InputError(f"--param {name}={value:g}: {exc}") from None
            self.ap.param_changed(name)
        self.telemetry = Telemetry(self.ap)
        self.endpoints: list[Endpoint] = []
        try:
            self.api = Endpoint("api", *api_ports(opts.instance), bind_host=opts.bind)
            self.endpoints.append(self.api)
            if opts.gcs:
                self.endpoints.append(Endpoint("gcs", *gcs_ports(opts.instance, opts.gcs_port), bind_host=opts.bind))
        except OSError:
            self.close()
            raise
        self.streams = {"api": Streams(ONBOARD_RATES, dt), "gcs": Streams(GCS_RATES, dt)}
        self.faults = LinkFaults(scenario.link, scenario.seed)
        self.lockstep = Lockstep(opts.time_mode == "lockstep", dt, opts.lockstep_timeout_s)
        self.response = ResponseTimer()
        self.handlers = Handlers(self.ap, self.telemetry, self.lockstep, self.streams, self._answered,
                                 self.response)
        self.speed = 1.0 if opts.time_mode != "speed" else opts.speed
        self._wall0 = time.perf_counter()
        self._sim0 = 0.0
        self._started = time.perf_counter()
        self._last_wall_heartbeat = -math.inf
        self._answer_seen = False
        self.overruns = 0
        self._statustext_id = 0
        self._api_batch: list[bytes] = []  # lockstep: API frames waiting for the next tick's datagram
        self.on_status: Callable[[], None] | None = None
        self._should_stop: Callable[[], bool] = lambda: False
        self._last_status = time.perf_counter()

    def close(self) -> None:
        for ep in self.endpoints:
            ep.close()

    # --- the loop ------------------------------------------------------------------------

    def run(self, should_stop: Callable[[], bool], until_s: float | None = None) -> None:
        """Run until ``should_stop()`` (checked between events) or simulated time ``until_s``."""
        ap = self.ap
        self._should_stop = should_stop
        if ap.steps == 0 and not self.lockstep.paused:
            self._at_step(0)
        while not should_stop():
            if until_s is not None and ap.t >= until_s - 1e-9:
                return
            if self.lockstep.paused:
                self._idle()
                if not self.lockstep.paused:
                    self._resync()
                    self._at_step(ap.steps)
                continue
            target = self._next_event(ap.steps)
            was_attached = self.lockstep.attached
            self._pace(target)
            if ap.steps < target:
                ap.advance(target - ap.steps)
            self._at_step(target)
            if was_attached and not self.lockstep.attached:
                self._flush_api()
                self._resync()
            self._periodic()

    def _next_event(self, step: int) -> int:
        """The next step at which something happens: the inner loop, a tick, a fault's release, a stream.
        With a lockstep client attached a stream wakes no step of its own: what falls due goes out at the
        next inner-loop step or tick, at most 4 ms late in simulated time (fewer steps, each a plant call
        and the bridge's bookkeeping; the client reads only the ticks)."""
        inner = self.inner_steps
        candidates = [(step // inner + 1) * inner]
        for name, streams in self.streams.items():
            if (name == "gcs" and not self.opts.gcs) or self.lockstep.attached:
                continue
            nxt = streams.next_step()
            if nxt is not None:
                candidates.append(max(nxt, step + 1))
        tick = self.lockstep.next_tick(step)
        if tick is not None:
            candidates.append(tick)
        release = self.faults.next_release()
        if release is not None:
            candidates.append(max(step + 1, math.ceil(release / self.dt - 1e-9)))
        return min(candidates)

    def _at_step(self, step: int) -> None:
        ap = self.ap
        if self.faults.origin_s is None and ap.origin_s is not None:
            self.faults.origin_s = ap.origin_s
        lock = self.lockstep
        if lock.is_tick(step):
            state = ap.plant.measured_state()
            ms = self.telemetry.time_boot_ms()
            lock.stats.ticks += 1
            frames = [self.api.encode(self.telemetry.builders[msg_id](state)) for msg_id in TICK_MSG_IDS]
            if not self.faults.active:  # one datagram per tick (what came due since, then the tick)
                self._api_batch.extend(frames)
                self._flush_api()
                self._wait_answer(ms)
            else:  # the fault model drops and delays each message on its own
                for msg_id, frame in zip(TICK_MSG_IDS, frames, strict=True):
                    delivered_now = self._send_api(frame, ms if msg_id == 30 else None)
                    if msg_id == 30 and delivered_now:
                        self._wait_answer(ms)
        self._release_delayed()
        if step % self.inner_steps == 0:
            ap.tick()
        self._streams_due(step)
        if ap.mode_beat_due:
            ap.mode_beat_due = False
            for ep in self.endpoints:
                self._send(ep, self.telemetry.heartbeat())
        self._send_statustexts()

    def _send_statustexts(self) -> None:
        """What the autopilot said (refusals, takeoff and Return notices): ArduPilot on every link, PX4 only
        on a link a ground station's HEARTBEAT came from. Real PX4 sent none to the node, a MAV_TYPE
        ONBOARD_CONTROLLER, on its onboard link, even for the arming it refused a pilot meanwhile
        (``tests_real_sitl/test_px4.py``); its reasons reach a companion only as EVENT (410)."""
        texts = self.ap.statustexts
        while texts:
            severity, text = texts.pop(0)
            self._statustext_id = self._statustext_id % 65535 + 1
            to = [ep for ep in self.endpoints if not self.ap.personality.is_px4 or ep.gcs_connected()]
            for msg in statustext_messages(severity, text, self._statustext_id):
                for ep in to:
                    self._send(ep, msg)

    def _streams_due(self, step: int) -> None:
        state = None
        attached = self.lockstep.attached
        for ep in self.endpoints:
            due = self.streams[ep.name].due(step)
            if not due:
                continue
            if state is None:
                state = self.ap.plant.measured_state()
            for msg_id in due:
                if attached and ep is self.api and msg_id in TICK_MSG_IDS:
                    continue
                self._send(ep, self.telemetry.builders[msg_id](state))

    # --- sending -------------------------------------------------------------------------

    def _send(self, ep: Endpoint, msg: object) -> None:
        frame = ep.encode(msg)  # type: ignore[arg-type]
        if ep is self.api:
            msg_id = msg.get_msgId()  # type: ignore[attr-defined]
            if msg_id == TICK_MSG_IDS[-1] and not self.lockstep.attached:
                self.response.attitude_sent()
            elif msg_id == HEARTBEAT_ID:
                self.ap.heartbeat_sent()
            self._send_api(frame, None)
        else:
            ep.send_frame(frame)

    def _send_api(self, frame: bytes, tick_ms: int | None) -> bool:
        """Through the link-fault model when it is active; True when sent (or batched) right now.

        In lockstep the API link's streams go out with the next tick, in one datagram: in simulated
        time they are at most a tick late, and the client wakes once per tick instead of once per
        message (half its work at 200 Hz)."""
        if not self.faults.active:
            if self.lockstep.attached:
                self._api_batch.append(frame)
            else:
                self.api.send_frame(frame)
            return True
        self.faults.offer(self.ap.t, frame, tick_ms)
        return False

    def _flush_api(self) -> None:
        if self._api_batch:
            self.api.send_frame(b"".join(self._api_batch))
            self._api_batch.clear()

    def _release_delayed(self) -> None:
        if self.faults.next_release() is None:
            return
        marker = None
        for frame, tick in self.faults.due(self.ap.t):
            self.api.send_frame(frame)
            if tick is not None:
                marker = tick
        if marker is not None and self.lockstep.attached:
            self._wait_answer(marker)

    # --- waiting -------------------------------------------------------------------------

    def _answered(self) -> None:
        self._answer_seen = True

    def _wait_answer(self, tick_ms: int) -> None:
        lock = self.lockstep
        lock.pending_ms = tick_ms
        self._answer_seen = False
        deadline = time.perf_counter() + lock.timeout_s
        while not self._answer_seen and lock.attached and not self._should_stop():
            remaining = deadline - time.perf_counter()
            if remaining <= 0.0:
                lock.timed_out()
                return
            self._poll(remaining)

    def _pace(self, target_step: int) -> None:
        if self.lockstep.attached:
            return
        if math.isinf(self.speed):
            self._poll(0.0)
            return
        wall_target = self._wall0 + (target_step * self.dt - self._sim0) / self.speed
        while True:
            wait = wall_target - time.perf_counter()
            if wait <= 0.0:
                self._poll(0.0)
                break
            self._poll(min(wait, POLL_MAX_S))
        if -wait > RESYNC_S:
            self.overruns += 1
            self._resync(target_step)

    def _resync(self, step: int | None = None) -> None:
        self._wall0 = time.perf_counter()
        self._sim0 = (self.ap.steps if step is None else step) * self.dt

    def _idle(self) -> None:
        """Lockstep before the first attach: time stands still; heartbeats on the wall clock (10 Hz)."""
        now = time.perf_counter()
        if now - self._last_wall_heartbeat >= IDLE_HEARTBEAT_S:
            self._last_wall_heartbeat = now
            for ep in self.endpoints:
                ep.send_frame(ep.encode(self.telemetry.heartbeat()))
        self._poll(POLL_MAX_S)
        self._periodic()

    def _poll(self, timeout: float) -> None:
        try:
            ready, _, _ = select.select(self.endpoints, [], [], max(0.0, timeout))
        except (OSError, ValueError):
            return
        for ep in ready:
            for msg, addr in ep.receive():
                self.handlers.handle(msg, ep, addr)
        self._send_statustexts()

    def _periodic(self) -> None:
        now = time.perf_counter()
        if self.on_status is not None and now - self._last_status >= 1.0:
            self._last_status = now
            self.on_status()

    @property
    def wall_s(self) -> float:
        return time.perf_counter() - self._started
