"""Where the simulated vehicle's home is on Earth: PX4 SITL's default (Zurich), AMSL altitude in metres.

Local ENU ``z`` is height above this altitude; the takeoff and Return rules read AMSL altitudes
against it, as PX4's navigator does.
"""

HOME_LAT_DEG, HOME_LON_DEG, HOME_ALT_M = 47.397742, 8.545594, 488.0
