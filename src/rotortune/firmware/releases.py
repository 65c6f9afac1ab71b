"""The firmware releases rotortune's PX4 and ArduPilot structures follow, and where each law is.

docs/firmware.md states both; tests/test_doc_facts.py checks that it states these. The laws
follow (not copy) the upstream files named, paths in PX4-Autopilot and ArduPilot's trees.

Examples
--------
>>> RELEASES["px4"], RELEASES["ardupilot"]
('PX4 v1.14', 'ArduCopter 4.5')
>>> SOURCES["px4"]["rate loop"][0]
'src/lib/rate_control/rate_control.cpp'
"""
from __future__ import annotations

#: the release each structure's parameters (names, defaults, ranges) and laws follow
RELEASES: dict[str, str] = {"px4": "PX4 v1.14", "ardupilot": "ArduCopter 4.5"}

#: per firmware, each part of the control path and the upstream files its law follows
SOURCES: dict[str, dict[str, tuple[str, ...]]] = {
    "px4": {
        "angle loop": ("src/modules/mc_att_control/AttitudeControl/AttitudeControl.cpp",),
        "rate loop": ("src/lib/rate_control/rate_control.cpp",
                      "src/modules/mc_rate_control/MulticopterRateControl.cpp"),
        "vertical": ("src/modules/mc_pos_control/PositionControl/PositionControl.cpp",),
        "output": ("src/lib/control_allocation/control_allocation/"
                   "ControlAllocationPseudoInverse.cpp",
                   "src/lib/control_allocation/control_allocation/"
                   "ControlAllocationSequentialDesaturation.cpp",
                   "src/lib/mixer_module/functions/FunctionMotors.hpp"),
        "gyro": ("src/modules/sensors/vehicle_angular_velocity/VehicleAngularVelocity.cpp",
                 "src/lib/mathlib/math/filter/LowPassFilter2p.hpp",
                 "src/lib/mathlib/math/filter/NotchFilter.hpp"),
    },
    "ardupilot": {
        "angle loop": ("libraries/AC_AttitudeControl/AC_AttitudeControl.cpp",
                       "libraries/AP_Math/control.cpp"),
        "rate loop": ("libraries/AC_PID/AC_PID.cpp",),
        "vertical": ("libraries/AC_AttitudeControl/AC_PosControl.cpp",),
        "output": ("libraries/AP_Motors/AP_MotorsMatrix.cpp",
                   "libraries/AP_Motors/AP_Motors_Thrust_Linearization.cpp"),
        "gyro": ("libraries/Filter/LowPassFilter2p.cpp", "libraries/Filter/NotchFilter.cpp",
                 "libraries/Filter/HarmonicNotchFilter.cpp",
                 "libraries/AP_Vehicle/AP_Vehicle.cpp"),
    },
}
