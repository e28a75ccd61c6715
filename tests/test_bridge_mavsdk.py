"""A MAVSDK (v4, native binding) script written for PX4 SITL flies the bridge unchanged.

discover -> health ok -> read parameters -> arm -> takeoff -> offboard attitude hover ->
stop (leaves OFFBOARD) -> inject a motor failure -> land -> disarm. The bridge runs at 4x
real time (MAVSDK keeps its own wall-clock timeouts, which a faster simulation only helps).
"""

from __future__ import annotations

import asyncio
import contextlib
import json
from pathlib import Path

import pytest

mavsdk = pytest.importorskip("mavsdk")

from mavsdk.asyncio import ComponentType, Configuration, Mavsdk  # noqa: E402
from mavsdk.asyncio.plugins.action import ActionAsync  # noqa: E402
from mavsdk.asyncio.plugins.failure import FailureAsync  # noqa: E402
from mavsdk.asyncio.plugins.offboard import Attitude, OffboardAsync  # noqa: E402
from mavsdk.asyncio.plugins.param import ParamAsync  # noqa: E402
from mavsdk.asyncio.plugins.telemetry import TelemetryAsync  # noqa: E402
from mavsdk.plugins.failure import FailureType, FailureUnit  # noqa: E402
from mavsdk.plugins.telemetry import FlightMode, LandedState  # noqa: E402

from sim_bridge.launcher import BridgeProcess  # noqa: E402

INSTANCE = 8
SPEED = 4.0


async def first(gen, predicate=lambda _: True, timeout: float = 20.0):
    """The first item of a MAVSDK stream that satisfies ``predicate``."""
    async def scan():
        async for item in gen:
            if predicate(item):
                return item
        return None

    return await asyncio.wait_for(scan(), timeout)


async def fly(instance: int) -> dict[str, object]:
    cfg = Configuration.create_with_component_type(ComponentType.COMPANION_COMPUTER)
    seen: dict[str, object] = {}
    async with Mavsdk(cfg) as sdk:
        await sdk.add_any_connection(f"udpin://127.0.0.1:{14540 + instance}")
        drone = await sdk.first_autopilot(timeout_s=15.0)
        assert drone is not None, "no autopilot discovered"
        tel, act, off = TelemetryAsync(drone), ActionAsync(drone), OffboardAsync(drone)
        par = ParamAsync(drone)

        assert await first(tel.subscribe_health_all_ok(), bool)
        seen["hover"] = await par.get_param_float("MPC_THR_HOVER")
        seen["loss_t"] = await par.get_param_float("COM_OF_LOSS_T")
        assert await par.get_param_int("SYS_FAILURE_EN") == 0
        await par.set_param_int("SYS_FAILURE_EN", 1)
        assert await par.get_param_int("SYS_FAILURE_EN") == 1
        fail = FailureAsync(drone)  # MAVSDK's failure plugin reads SYS_FAILURE_EN once, when created
        await par.set_param_float("MIS_TAKEOFF_ALT", 3.0)

        await act.arm()
        assert await first(tel.subscribe_armed(), bool)
        await act.takeoff()
        await first(tel.subscribe_position(), lambda p: p.relative_altitude_m > 2.8)
        await first(tel.subscribe_flight_mode(), lambda m: m == FlightMode.HOLD)

        yaw = (await first(tel.subscribe_attitude_euler())).yaw_deg
        hover = Attitude(0.0, 0.0, yaw, float(seen["hover"]))
        await off.set_attitude(hover)  # MAVSDK streams it at 20 Hz from now on
        await asyncio.sleep(1.5 / SPEED + 0.2)  # PX4's entry rule: about 1 s of stream first
        await off.start()
        assert await first(tel.subscribe_flight_mode(), lambda m: m == FlightMode.OFFBOARD)
        alt0 = (await first(tel.subscribe_position())).relative_altitude_m
        for _ in range(20):  # 2 s wall, 8 s simulated: hover at MPC_THR_HOVER holds altitude
            await off.set_attitude(hover)
            await asyncio.sleep(0.1)
        seen["alt_drift"] = (await first(tel.subscribe_position())).relative_altitude_m - alt0
        await off.stop()
        seen["after_stop"] = await first(tel.subscribe_flight_mode(), lambda m: m != FlightMode.OFFBOARD)

        await fail.inject(FailureUnit.SYSTEM_MOTOR, FailureType.WRONG, 1)
        await act.land()
        await first(tel.subscribe_landed_state(), lambda s: s == LandedState.ON_GROUND, timeout=40.0)
        with contextlib.suppress(Exception):  # PX4 may have auto-disarmed already (COM_DISARM_LAND)
            await act.disarm()
        assert await first(tel.subscribe_armed(), lambda a: not a) is False
    return seen


def test_mavsdk_px4_flight(tmp_path: Path) -> None:
    status_file = tmp_path / "status.json"
    args = ["--instance", str(INSTANCE), "--speed", str(SPEED), "--no-gcs", "--status-json", str(status_file)]
    with BridgeProcess(args) as bridge:
        seen = asyncio.run(asyncio.wait_for(fly(INSTANCE), 120.0))
    assert bridge.summary, bridge.output
    status = json.loads(status_file.read_text())
    assert 0.3 < float(seen["hover"]) < 0.5  # the paper plant's true hover thrust: 1.2 kg * g / 30 N
    assert seen["loss_t"] == pytest.approx(1.0)
    assert abs(float(seen["alt_drift"])) < 0.3
    assert seen["after_stop"] == FlightMode.HOLD
    vehicle = status["vehicle"]
    # disarmed, PX4 is back in the last mode the user chose that can arm: Hold (MAVSDK's offboard stop), not LAND
    assert vehicle["mode"] == "AUTO.LOITER" and not vehicle["armed"] and vehicle["landed"]
    assert not vehicle["crashed"]
    assert vehicle["failures_injected"] == 1 and vehicle["motor_faults"] == {"1": "wrong"}
    assert status["frames"]["rejected"] == 0
