"""Firmware parameters: PX4 and ArduPilot allocation, thrust curves, parameter files.

Parameters (`rotortune.core.firmware_params`, below the airframe that validates with it)
    `check`, `defaults`, `spec`           -- the documented table: ranges, units, types
PX4 (`px4`)
    `rotor_params`                        -- CA_ROTORn_* of the vehicle's motors
    `px4_allocation`, `Px4Allocation`     -- effectiveness, normalised pseudo-inverse, scale
    `thrust_to_command`, `command_to_thrust` -- THR_MDL_FAC
ArduPilot (`ardupilot`)
    `motor_factors`, `ardupilot_mixer`    -- roll/pitch/yaw/throttle factors, frame, Lua script
    `thrust_to_actuator`, `actuator_to_thrust` -- MOT_THST_EXPO with battery compensation
Derived
    `fit_thrust_curve`                    -- the one global curve and its per-unit error
    `derive`, `Derived`                   -- everything the firmware needs besides gains
Files (exporting a gains file: `rotortune.export`)
    `write_params`, `read_params`, `params_from_log`

Examples
--------
>>> import rotortune.firmware as fw
>>> from rotortune.airframe.vehicle import load_vehicle
>>> falcon = load_vehicle("falcon-v5")
>>> fw.ardupilot_mixer(falcon).frame, fw.motor_factors(falcon).shape
('octa-quad X8', (8, 4))
>>> d = fw.derive(falcon, "px4")
>>> d.params["CA_ROTOR_COUNT"], round(d.params["MPC_THR_HOVER"], 3)
(8, 0.468)
>>> fw.check("px4", {"MC_ROLLRATE_P": 0.6}, clamp=True)
({'MC_ROLLRATE_P': 0.5}, ['MC_ROLLRATE_P = 0.6 clamped to 0.5 (range [0.01, 0.5])'])
"""
from rotortune.core.firmware_params import check, defaults, spec
from rotortune.firmware.ardupilot import actuator_to_thrust, motor_factors, thrust_to_actuator
from rotortune.firmware.ardupilot import mixer as ardupilot_mixer
from rotortune.firmware.derive import Derived, derive
from rotortune.firmware.files import params_from_log, read_params, write_params
from rotortune.firmware.px4 import (
                                    Px4Allocation,
                                    command_to_thrust,
                                    rotor_params,
                                    thrust_to_command,
)
from rotortune.firmware.px4 import allocation as px4_allocation
from rotortune.firmware.thrust_curve import ThrustCurveFit, fit_thrust_curve, hover_throttle

__all__ = [
    "Derived", "Px4Allocation", "ThrustCurveFit", "actuator_to_thrust",
    "ardupilot_mixer", "check", "command_to_thrust", "defaults", "derive",
    "fit_thrust_curve", "hover_throttle", "motor_factors", "params_from_log", "px4_allocation",
    "read_params", "rotor_params", "spec", "thrust_to_actuator", "thrust_to_command",
    "write_params",
]
