"""The layout of the kernel's gains vector, by name: the loops' gains, then the structure's block.

The gains vector holds `N_GAIN` values per loop (roll, pitch, yaw, vertical) and then the
controller structure's fixed parameters (the firmware block). Offsets are named here once.

Examples
--------
>>> N_GAINS == F0 + N_FIRMWARE, F0
(True, 36)
>>> STRUCTURE_IDS["px4"] == STRUCTURE_PX4
True
"""
from __future__ import annotations

from typing import Literal

# ---- gains vector: N_GAIN values per loop, loops roll, pitch, yaw (angle P + rate PID) and
# vertical (altitude P + vertical-speed PID; ArduPilot adds its acceleration loop: G_MID is
# then the velocity P and the PID acts on vertical acceleration), then the controller
# structure's fixed parameters (firmware block, `F_*`, zero for the cascade).
LOOPS = ("roll", "pitch", "yaw", "vertical")
G_OUTER, G_P, G_I, G_D, G_FF, G_CUTOFF, G_ILIM, G_OLIM, G_MID = range(9)
N_GAIN = 9
GAIN_NAMES = ("outer_p", "p", "i", "d", "ff", "d_cutoff_hz", "i_limit", "output_limit", "mid_p")
NO_LIMIT = 1e30
STRUCTURE_CASCADE, STRUCTURE_PX4, STRUCTURE_ARDUPILOT = 0, 1, 2
Structure = Literal["cascade", "px4", "ardupilot"]
STRUCTURE_NAMES: dict[int, Structure] = {STRUCTURE_CASCADE: "cascade", STRUCTURE_PX4: "px4",
                                         STRUCTURE_ARDUPILOT: "ardupilot"}
STRUCTURE_IDS: dict[str, int] = {name: k for k, name in STRUCTURE_NAMES.items()}
F0 = N_GAIN * len(LOOPS)
# firmware block, offsets from F0; per-loop entries take 4 slots (roll, pitch, yaw, vertical),
# per-axis ones 3; 0 means "off" for filters and limits
(F_STRUCTURE, F_CURVE, F_HOVER, F_THR_MIN, F_THR_MAX, F_SPIN_MIN, F_SPIN_MAX, F_BAT_MAX,
 F_BAT_MIN, F_YAW_HEADROOM, F_THR_MIX, F_GYRO_HZ, F_VZ_UP, F_VZ_DOWN) = range(14)
F_FLTT = 14          # AC_PID target filter, Hz (4 loops)
F_FLTE = 18          # AC_PID error filter, Hz (4 loops)
F_ACC_LIM = 22       # ArduPilot angular acceleration limits of the angle loops, rad/s² (3)
F_RATE_MAX = 25      # rate setpoint limits, rad/s (3)
F_YAW_WEIGHT = 28    # PX4 MC_YAW_WEIGHT: the yaw share of the attitude error
F_NOTCH = 29         # PX4's static gyro notches: NF0 centre, NF0 bandwidth, NF1 ..., Hz (4)
F_HNOTCH = 33        # ArduPilot's harmonic notch (INS_HNTCH_*, 7): FREQ (0: off), BW, ATT,
#                      REF, HMNCS (bitmask), MODE (0 fixed, 1 throttle), FM_RAT
F_DNF = 40           # PX4's ESC-RPM notches (IMU_GYRO_DNF_*, 3): harmonics (0: off), MIN, BW
N_FIRMWARE = 43
N_GAINS = F0 + N_FIRMWARE  # length of a gains vector
