"""Firmware parameters: PX4 and ArduPilot allocation, thrust curves, parameter files.

Parameters (`params`)
    `check`, `defaults`, `spec`           -- the documented table: ranges, units, types
PX4 (`px4`)
    `rotor_params`                        -- CA_ROTORn_* of the vehicle's motors
    `px4_allocation`, `Px4Allocation`     -- effectiveness, normalised pseudo-inverse, scale
    `thrust_to_command`, `command_to_thrust` -- THR_MDL_FAC
ArduPilot (`ardupilot`)
    `motor_factors`, `ardupilot_mixer`    -- roll/pitch/yaw/throttle factors, frame, Lua script
    `thrust_to_actuator`, `actuator_to_thrust` -- MOT_THST_EXPO with battery compensation
Derived and exported
    `fit_thrust_curve`                    -- the one global curve and its per-unit error
    `derive`, `Derived`                   -- everything the firmware needs besides gains
    `export`, `Export`                    -- gains file + derived, checked, written
Files
    `write_params`, `read_params`, `params_from_log`
"""
from .ardupilot import actuator_to_thrust, motor_factors, thrust_to_actuator
from .ardupilot import mixer as ardupilot_mixer
from .derive import Derived, derive
from .export import Export, export
from .files import params_from_log, read_params, write_params
from .params import check, defaults, spec
from .px4 import Px4Allocation, command_to_thrust, rotor_params, thrust_to_command
from .px4 import allocation as px4_allocation
from .thrust_curve import ThrustCurveFit, fit_thrust_curve, hover_throttle

__all__ = [
    "Derived", "Export", "Px4Allocation", "ThrustCurveFit", "actuator_to_thrust",
    "ardupilot_mixer", "check", "command_to_thrust", "defaults", "derive", "export",
    "fit_thrust_curve", "hover_throttle", "motor_factors", "params_from_log", "px4_allocation",
    "read_params", "rotor_params", "spec", "thrust_to_actuator", "thrust_to_command",
    "write_params",
]
