"""True plant parameters, as plain data, so that one schema checks a whole profile file.

Only ``sim_bridge`` builds plants from these; the onboard node never reads them.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from rasmc_offboard.core.config import bounds

Vec3 = tuple[float, float, float]


@dataclass(frozen=True)
class SensorNoise:
    """Standard deviations of the state estimate the controller is given (white, per sample)."""

    position_m: float = field(default=0.0, metadata=bounds(ge=0.0))
    velocity_mps: float = field(default=0.0, metadata=bounds(ge=0.0))
    attitude_rad: float = field(default=0.0, metadata=bounds(ge=0.0))
    rate_rad_s: float = field(default=0.0, metadata=bounds(ge=0.0))


@dataclass(frozen=True)
class PaperPlantParams:
    """Paper Eq. 20's coefficients (Section 4's numbers in ``config/paper.yaml``)."""

    mass_kg: float = field(metadata=bounds(gt=0.0))
    inertia_kgm2: Vec3 = field(metadata=bounds(gt=0.0))
    drag_translational_ns_m: Vec3 = field(metadata=bounds(ge=0.0))
    drag_rotational_nms_rad: Vec3 = field(metadata=bounds(ge=0.0))
    gravity_mps2: float = field(default=9.81, metadata=bounds(gt=0.0))
    sensor_noise: SensorNoise = field(default_factory=SensorNoise)


@dataclass(frozen=True)
class F450Params:
    """A realistic F450: rigid body, X mixer, rotor limits, motor lag, drag on air-relative velocity.

    Sources per value are cited in ``config/f450.yaml`` (see ``shared/docs/f450-params.md``).
    """

    mass_kg: float = field(metadata=bounds(gt=0.0))
    inertia_kgm2: Vec3 = field(metadata=bounds(gt=0.0))
    arm_length_m: float = field(metadata=bounds(gt=0.0))
    rotor_thrust_coeff_n_per_rad2_s2: float = field(metadata=bounds(gt=0.0))
    rotor_torque_coeff_nm_per_rad2_s2: float = field(metadata=bounds(gt=0.0))
    rotor_speed_max_rad_s: float = field(metadata=bounds(gt=0.0))
    motor_time_constant_s: float = field(metadata=bounds(gt=0.0))
    drag_linear_ns_m: Vec3 = field(metadata=bounds(ge=0.0))
    drag_quadratic_ns2_m2: float = field(default=0.0, metadata=bounds(ge=0.0))
    drag_rotational_nms_rad: Vec3 = field(default=(0.0, 0.0, 0.0), metadata=bounds(ge=0.0))
    rotor_speed_min_rad_s: float = field(default=0.0, metadata=bounds(ge=0.0))
    gravity_mps2: float = field(default=9.81, metadata=bounds(gt=0.0))
    sensor_noise: SensorNoise = field(default_factory=SensorNoise)

    def check(self) -> list[tuple[str, str]]:
        if self.rotor_speed_min_rad_s >= self.rotor_speed_max_rad_s:
            return [("rotor_speed_min_rad_s", "must be below rotor_speed_max_rad_s")]
        weight = self.mass_kg * self.gravity_mps2
        b = self.rotor_thrust_coeff_n_per_rad2_s2
        if 4.0 * b * self.rotor_speed_max_rad_s**2 <= weight:
            return [("rotor_speed_max_rad_s", f"four rotors at this speed cannot lift the weight ({weight:.2f} N)")]
        if 4.0 * b * self.rotor_speed_min_rad_s**2 >= weight:
            return [("rotor_speed_min_rad_s", f"four rotors at idle already lift the weight ({weight:.2f} N)")]
        return []


@dataclass(frozen=True)
class RotorpyParams:
    """rotorpy's ``Multirotor`` with one of its own airframes (``rotorpy.vehicles.<airframe>_params``).

    The airframe's numbers are rotorpy's; the scales are the model error a campaign draws (1 = as shipped):
    mass, each principal inertia, and every aerodynamic coefficient (parasitic drag, rotor drag, induced
    inflow, translational lift). ``sim_bridge/rotorpy_plant.py`` builds the plant; ``docs/plants.md`` says how.
    """

    airframe: str = "hummingbird"
    mass_scale: float = field(default=1.0, metadata=bounds(gt=0.0))
    inertia_scale: Vec3 = field(default=(1.0, 1.0, 1.0), metadata=bounds(gt=0.0))
    aero_scale: float = field(default=1.0, metadata=bounds(ge=0.0))
    aero: bool = True
    gravity_mps2: float = field(default=9.81, metadata=bounds(gt=0.0))
    sensor_noise: SensorNoise = field(default_factory=SensorNoise)
