"""The named signals of a run: measured channels, reference columns, axes and what each tracks.

Examples
--------
>>> response_columns("vertical", inner_only=True)
(3, 7, -1.0)
>>> CHANNELS[response_columns("pitch", inner_only=False)[1]]
'pitch_rad'
"""
from __future__ import annotations

CHANNELS = ("roll_rad", "pitch_rad", "yaw_rad", "roll_rate_rad_s", "pitch_rate_rad_s",
            "yaw_rate_rad_s", "altitude_m", "vertical_speed_m_s")
REFERENCE = ("roll_rad", "pitch_rad", "yaw_rad", "altitude_m")
AXES = ("roll", "pitch", "yaw", "vertical")
PLANT_AXES = {"roll": ("roll",), "pitch": ("pitch",), "yaw": ("yaw",), "vertical": ("vertical",),
              "stand-roll": ("roll",), "stand-pitch": ("pitch",),
              "full": ("roll", "pitch", "yaw", "vertical")}


def response_columns(axis: str, inner_only: bool) -> tuple[int, int, float]:
    """(reference column, output channel, sign) of an axis' tracked signal: the angle (or
    altitude), or with `inner_only` the rate (or the climb rate, up) its inner loop tracks."""
    k = AXES.index(axis)
    if k < 3:
        return k, (3 + k if inner_only else k), 1.0
    return 3, (7 if inner_only else 6), (-1.0 if inner_only else 1.0)
