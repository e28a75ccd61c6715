"""Before the flight: what the autopilot will do with the node's setpoints, and refusing what it would ignore.

Run once between the first HEARTBEAT and the first tick. A setting that would make the
setpoints meaningless (a PX4 without a torque handler, ArduPilot reading thrust as a climb rate,
a fault plan the vehicle does not allow) is a ``NodeRefusal`` naming the fix: exit 2, not worth
a restart. What only changes how the setpoints are shaped (hover throttle, angle boost, the
attitude response's time constant) is read, logged, and handed to the control step.
"""

from __future__ import annotations

import asyncio
import math
from dataclasses import dataclass

from pymavlink.dialects.v20 import common as mavlink

from rasmc_offboard.core.modes import px4_offboard_loss_action
from rasmc_offboard.onboard.attitude_response import AttitudeResponse, slow_response_warning
from rasmc_offboard.onboard.autopilot_client import MAV_RESULT_ACCEPTED, AutopilotClient
from rasmc_offboard.onboard.fault_plan import FaultPlan, check_plan_allowed
from rasmc_offboard.onboard.flight_log import FlightLog
from rasmc_offboard.onboard.hover_thrust import HoverThrustEstimator
from rasmc_offboard.onboard.rate_command import TargetShaping

PX4_ACTUATOR_LAST = (1, 13)  # PX4 acts on SET_ACTUATOR_CONTROL_TARGET up to v1.13 only
ACCEL_PARAMS = ("ATC_ACCEL_R_MAX", "ATC_ACCEL_P_MAX", "ATC_ACCEL_Y_MAX")  # ArduPilot, cdeg/s^2; 0: no limit


class NodeError(RuntimeError):
    """The flight could not go ahead (no vehicle, refused command)."""


class NodeRefusal(NodeError):  # noqa: N818 - a refusal, not an error of the node
    """The flight must not go ahead as configured (exit 2: bad input, not worth a restart)."""


async def refuse_ignored_setpoints(client: AutopilotClient, autopilot: str, setpoint: str, log: FlightLog) -> None:
    """Refuse a setpoint kind the autopilot ignores, naming one it accepts."""
    if setpoint != "actuator":
        return
    if autopilot == "ardupilot":
        raise NodeRefusal("ArduPilot has no handler for SET_ACTUATOR_CONTROL_TARGET (torque setpoints would be "
                          "ignored); use --setpoint attitude")
    client.request_message(mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
    for _ in range(150):
        if client.status.version is not None:
            break
        await asyncio.sleep(0.01)
    version = client.status.version
    log.event("autopilot_version", None, version=list(version) if version else None)
    if version is None or version[:2] > PX4_ACTUATOR_LAST:
        shown = "unknown (no AUTOPILOT_VERSION)" if version is None else ".".join(map(str, version))
        raise NodeRefusal(f"PX4 {shown} ignores SET_ACTUATOR_CONTROL_TARGET (only PX4 <= 1.13 acts on it, "
                          "and OFFBOARD is refused with only that stream); use --setpoint attitude")


@dataclass(frozen=True)
class AutopilotParams:
    angle_boost: bool  # ArduPilot ATC_ANGLE_BOOST: it divides our throttle by cos(tilt) itself
    attitude_time_constant_s: float | None  # PX4 1 / MC_ROLL_P, ArduPilot ATC_INPUT_TC
    # ArduPilot: how it shapes attitude targets (its ATC_INPUT_TC and ATC_ACCEL_*_MAX), for the node to shape
    # rate setpoints' targets alike (rate_command.py); None on PX4, which shapes none
    shaping: TargetShaping | None = None
    # for the operator before the flight, logged and printed by ``OffboardNode.warn`` (a slow attitude response
    # is only logged, here)
    warnings: tuple[str, ...] = ()


def dead_node_warning(com_obl_rc_act: float | None, nav_rcl_act: float | None) -> str | None:
    """PX4's failsafe for a node that dies in OFFBOARD, when it is none at all (``px4_offboard_loss_action``
    with no RC: the companion's usual case, and the bench's)."""
    if com_obl_rc_act is None or nav_rcl_act is None:
        return None
    if px4_offboard_loss_action(int(com_obl_rc_act), int(nav_rcl_act), rc=False) is not None:
        return None
    return (f"if this node dies in OFFBOARD, PX4 has no failsafe to take without an RC: COM_OBL_RC_ACT "
            f"{int(com_obl_rc_act)} needs one and falls back to NAV_RCL_ACT {int(nav_rcl_act)} (no action), so "
            "the vehicle stays in OFFBOARD with no setpoint (README, \"A node that dies\"); "
            "set COM_OBL_RC_ACT to 4 (Land) or 5 (Hold), or NAV_RCL_ACT to 1 (Hold), 2 (Return) or 3 (Land)")


async def read_autopilot_params(client: AutopilotClient, autopilot: str, hover: HoverThrustEstimator,
                                log: FlightLog) -> AutopilotParams:
    """What the autopilot does to our setpoints: hover throttle (seeds ``hover``), angle boost, attitude
    shaping."""
    read = client.read_param
    if autopilot == "px4":
        names = ("MPC_THR_HOVER", "MC_ROLL_P", "MC_PITCH_P", "COM_OF_LOSS_T", "COM_OBL_RC_ACT", "NAV_RCL_ACT")
    else:
        names = ("MOT_THST_HOVER", "ATC_ANGLE_BOOST", "ATC_INPUT_TC", "GUID_OPTIONS", "GUID_TIMEOUT",
                 *ACCEL_PARAMS)
    values = dict(zip(names, await asyncio.gather(*(read(name) for name in names)), strict=True))
    hover_name = names[0]
    seed = values[hover_name]
    if seed is not None and 0.05 < seed < 0.95:
        hover.hover = seed
    log.event("hover_thrust_seed", None, value=hover.hover,
              source=hover_name if seed is not None and 0.05 < seed < 0.95 else "profile")
    angle_boost = False
    shaping = None
    dead_node = None
    if autopilot == "px4":
        p = values["MC_ROLL_P"]
        attitude_tc = 1.0 / p if p else None  # PX4's attitude P loop: first order, tau = 1 / P
        dead_node = dead_node_warning(values["COM_OBL_RC_ACT"], values["NAV_RCL_ACT"])
    else:
        options = values["GUID_OPTIONS"]
        if options is None or not int(options) & 8:
            raise NodeRefusal("ArduPilot reads SET_ATTITUDE_TARGET thrust as a climb rate unless GUID_OPTIONS "
                              "bit 3 (value 8) is set; set GUID_OPTIONS to include 8 (then reboot)")
        boost = values["ATC_ANGLE_BOOST"]
        angle_boost = boost is None or bool(boost)  # absent means its default: on
        attitude_tc = values["ATC_INPUT_TC"]
        if attitude_tc is not None:
            r, p, y = (math.radians(values[n] / 100.0) if values[n] else 0.0 for n in ACCEL_PARAMS)
            shaping = TargetShaping(attitude_tc, (r, p, y))
    log.event("autopilot_params", None, angle_boost_compensated=angle_boost,
              attitude_time_constant_s=attitude_tc, **values)
    slow = slow_response_warning(AttitudeResponse(attitude_tc, 0.0)) if attitude_tc is not None else None
    if slow:
        log.event("warning", None, what=slow)
    return AutopilotParams(angle_boost, attitude_tc, shaping, (dead_node,) if dead_node else ())


async def check_fault_plan(client: AutopilotClient, autopilot: str, plan: FaultPlan, allowed: bool,
                           log: FlightLog) -> None:
    """A fault plan runs only where both the operator (``--allow-fault-injection``) and PX4 allow it."""
    enabled = await client.read_param("SYS_FAILURE_EN") if autopilot == "px4" else None
    refusal = check_plan_allowed(allowed, enabled, plan)
    log.event("fault_plan_check", None, allowed=refusal is None, reason=refusal, sys_failure_en=enabled,
              events=len(plan.events))
    if refusal:
        raise NodeRefusal(f"fault plan refused: {refusal}")


async def request_streams(client: AutopilotClient, rates_hz: dict[int, float], log: FlightLog) -> None:
    """SET_MESSAGE_INTERVAL for each message id; a refusal is logged (the default rate may do)."""
    for message_id, rate in rates_hz.items():
        result = await client.set_message_interval(message_id, rate)
        if result != MAV_RESULT_ACCEPTED:
            log.event("message_interval_refused", None, message=message_id, result=result)
