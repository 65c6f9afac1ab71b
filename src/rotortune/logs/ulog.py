"""PX4 ULog files (pyulog) as a `Log`: attitude, setpoints, rates, outputs, battery, altitude.

Topics map to canonical SI fields; a topic the log lacks is an absent stream, listed in notes.
Timestamps are validated (`clean_streams`): samples out of order or far beyond the recording
are dropped with a note; what pyulog prints while parsing becomes notes, never stdout.
"""
from __future__ import annotations

import contextlib
import io
import re
from pathlib import Path

import numpy as np

from rotortune.core.errors import InputError
from rotortune.logs.log import Log, clean_streams


class _TrackedFile(io.BufferedReader):
    """A file that remembers where reading stopped and the last read that came up short."""

    stop = 0
    short: tuple[int, int, int] | None = None  # (position before, asked, got)

    def read(self, size=-1):
        before = self.tell()
        data = super().read(size)
        if size is not None and 0 < len(data) < size:  # a partial read: the file ends here
            self.short = (before, size, len(data))
        return data

    def close(self):
        if not self.closed:
            self.stop = self.tell()
        super().close()


def _euler_from_q(w, x, y, z) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """ZYX (yaw, pitch, roll) Euler angles in rad of Hamilton quaternions, as roll, pitch, yaw."""
    from scipy.spatial.transform import Rotation

    q = np.column_stack([x, y, z, w])
    with np.errstate(all="ignore"):  # corrupt samples: huge values, nan angles
        bad = ~np.all(np.isfinite(q * q), axis=1) | (np.linalg.norm(q, axis=1) == 0)
        q[bad] = [0.0, 0.0, 0.0, 1.0]
        yaw, pitch, roll = Rotation.from_quat(q).as_euler("ZYX").T
    for a in (roll, pitch, yaw):
        a[bad] = np.nan
    return roll, pitch, yaw


def _has(d: dict, *names: str) -> bool:
    return all(n in d for n in names)


def read_ulog(path: str | Path) -> Log:
    """Read a PX4 ULog file.

    Streams (of each topic the instance that carries data, `_instances`), in priority order:
    ``vehicle_attitude`` (roll/pitch/yaw_rad from q, and rates where the old topic has them),
    ``vehicle_attitude_setpoint`` (roll/pitch/yaw_sp_rad from q_d, or ``*_body`` on old logs),
    ``vehicle_rates_setpoint`` (``*_rate_sp_rad_s``), ``vehicle_angular_velocity`` and
    ``sensor_combined``, ``sensor_gyro`` (``*_rate_rad_s``, the first found wins),
    ``vehicle_status`` (``armed`` 1/0, ``flight_mode`` nav_state, ``altitude_hold`` 1/0),
    ``actuator_motors`` (``motor_i`` 0..1),
    ``actuator_outputs`` (``motor_i`` PWM us), ``actuator_controls_0`` (normalised torque and
    thrust demands), ``battery_status`` (``voltage_v``), ``vehicle_local_position`` and
    ``vehicle_local_position_setpoint`` (``altitude[_sp]_m`` up, ``vertical_speed[_sp]_m_s``
    NED down). Times are in s from the log start.

    Timestamps out of order, or far before or beyond the rest of the log, are dropped per
    topic with a note (`clean_streams`); pyulog's messages, corruption it skipped and a file
    cut inside a message become notes too. `InputError` when no usable sample remains.

    Examples
    --------
    A ULog of six ``vehicle_attitude`` samples (rolled 0.1 rad) and one parameter, written
    byte by byte (header, format, parameter, subscription, data messages):

    >>> import math, struct, tempfile
    >>> def message(kind, body):
    ...     return struct.pack("<HB", len(body), ord(kind)) + body
    >>> q = (math.cos(0.05), math.sin(0.05), 0.0, 0.0)
    >>> data = (b"ULog" + bytes([1, 0x12, 0x35, 1]) + struct.pack("<Q", 0)
    ...         + message("F", b"vehicle_attitude:uint64_t timestamp;float[4] q;")
    ...         + message("P", bytes([19]) + b"float MC_ROLLRATE_P" + struct.pack("<f", 0.15))
    ...         + message("A", struct.pack("<BH", 0, 0) + b"vehicle_attitude")
    ...         + b"".join(message("D", struct.pack("<HQ4f", 0, 4000 * k, *q)) for k in range(6)))
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     path = Path(tmp) / "flight.ulg"
    ...     _ = path.write_bytes(data)
    ...     log = read_ulog(path)
    >>> log.format, list(log.streams), round(log.streams["vehicle_attitude"].rate_hz, 3)
    ('ulog', ['vehicle_attitude'], 250.0)
    >>> log.streams["vehicle_attitude"].fields["roll_rad"].round(4)
    array([0.1, 0.1, 0.1, 0.1, 0.1, 0.1])
    >>> {k: round(v, 4) for k, v in log.parameters.items()}, log.notes[0]
    ({'MC_ROLLRATE_P': 0.15}, 'topic vehicle_attitude_setpoint not in the log')
    """
    from pyulog import ULog

    path = Path(path)
    chatter = io.StringIO()  # pyulog print()s warnings while parsing: they become notes
    try:
        size = path.stat().st_size
        fh = _TrackedFile(io.FileIO(path, "rb"))
        with fh, contextlib.redirect_stdout(chatter), contextlib.redirect_stderr(chatter):
            ulog = ULog(fh)
    except Exception as exc:  # noqa: BLE001 -- pyulog raises bare exceptions on corrupt files
        said = " ".join(chatter.getvalue().split())
        raise InputError(f"not a readable ULog file ({exc}" + (f"; pyulog: {said[:200]}"
                         if said else "") + ")", file=path) from None
    read_notes = _read_notes(ulog, fh, size, chatter.getvalue())

    t_start = ulog.start_timestamp
    notes: list[str] = []
    topics = _instances(ulog.data_list, notes)
    streams: dict[str, tuple[np.ndarray, dict]] = {}  # raw, validated at the end

    def add(name: str, data: dict, fields: dict[str, np.ndarray]) -> None:
        streams[name] = (np.asarray(data["timestamp"], dtype=float), fields)

    def topic(name: str) -> dict | None:
        data = topics.get(name)
        if data is None:
            notes.append(f"topic {name} not in the log")
        return data

    if (d := topic("vehicle_attitude")) is not None and _has(d, "q[0]", "q[1]", "q[2]", "q[3]"):
        r, p, y = _euler_from_q(d["q[0]"], d["q[1]"], d["q[2]"], d["q[3]"])
        f = {"roll_rad": r, "pitch_rad": p, "yaw_rad": y}
        if _has(d, "rollspeed", "pitchspeed", "yawspeed"):  # before PX4 1.11
            f.update(roll_rate_rad_s=d["rollspeed"], pitch_rate_rad_s=d["pitchspeed"],
                     yaw_rate_rad_s=d["yawspeed"])
        add("vehicle_attitude", d, f)

    if (d := topic("vehicle_attitude_setpoint")) is not None:
        f = {}
        q_ok = _has(d, "q_d[0]", "q_d[1]", "q_d[2]", "q_d[3]")
        if q_ok:
            qn = np.sqrt(sum(np.asarray(d[f"q_d[{i}]"], float) ** 2 for i in range(4)))
            q_ok = bool(np.any(qn > 0.5))
        if q_ok:
            r, p, y = _euler_from_q(d["q_d[0]"], d["q_d[1]"], d["q_d[2]"], d["q_d[3]"])
            f = {"roll_sp_rad": r, "pitch_sp_rad": p, "yaw_sp_rad": y}
        elif _has(d, "roll_body", "pitch_body", "yaw_body"):
            f = {"roll_sp_rad": d["roll_body"], "pitch_sp_rad": d["pitch_body"],
                 "yaw_sp_rad": d["yaw_body"]}
        if f:
            add("vehicle_attitude_setpoint", d, f)
        else:
            notes.append("vehicle_attitude_setpoint has neither q_d nor roll/pitch/yaw_body")

    if (d := topic("vehicle_rates_setpoint")) is not None and _has(d, "roll", "pitch", "yaw"):
        add("vehicle_rates_setpoint", d, {"roll_rate_sp_rad_s": d["roll"],
                                          "pitch_rate_sp_rad_s": d["pitch"],
                                          "yaw_rate_sp_rad_s": d["yaw"]})

    d = topics.get("vehicle_angular_velocity")
    if d is not None and _has(d, "xyz[0]", "xyz[1]", "xyz[2]"):
        add("vehicle_angular_velocity", d, {"roll_rate_rad_s": d["xyz[0]"],
                                            "pitch_rate_rad_s": d["xyz[1]"],
                                            "yaw_rate_rad_s": d["xyz[2]"]})
    d = topics.get("sensor_combined")
    if d is not None and _has(d, "gyro_rad[0]", "gyro_rad[1]", "gyro_rad[2]"):
        add("sensor_combined", d, {"roll_rate_rad_s": d["gyro_rad[0]"],
                                   "pitch_rate_rad_s": d["gyro_rad[1]"],
                                   "yaw_rate_rad_s": d["gyro_rad[2]"]})
    d = topics.get("sensor_gyro")
    if d is not None and _has(d, "x", "y", "z"):
        add("sensor_gyro", d, {"roll_rate_rad_s": d["x"], "pitch_rate_rad_s": d["y"],
                               "yaw_rate_rad_s": d["z"]})
    rate_from = [s for s in ("vehicle_angular_velocity", "sensor_combined", "sensor_gyro")
                 if s in streams]
    if not rate_from:
        notes.append("no body-rate topic (vehicle_angular_velocity, sensor_combined or "
                     "sensor_gyro)")
    elif rate_from[0] != "vehicle_angular_velocity":
        notes.append(f"body rates from {rate_from[0]} (raw gyro: no vehicle_angular_velocity)")

    d = topics.get("vehicle_status")
    if d is not None:
        f = {}
        if "arming_state" in d:  # ARMING_STATE_ARMED = 2
            f["armed"] = (np.asarray(d["arming_state"]) == 2).astype(float)
        if "nav_state" in d:
            mode = np.asarray(d["nav_state"], float)
            f["flight_mode"] = mode
            f["altitude_hold"] = (~np.isin(mode, _PX4_NO_ALTITUDE_HOLD)).astype(float)
        if f:
            add("vehicle_status", d, f)

    d = topics.get("actuator_motors")
    if d is not None:
        f = {f"motor_{i}": d[f"control[{i}]"] for i in range(12) if f"control[{i}]" in d
             and np.any(np.isfinite(d[f"control[{i}]"]))}
        if f:
            add("actuator_motors", d, f)
            notes.append("actuator_motors: motor_i normalised 0..1")
    d = topics.get("actuator_outputs")
    if d is not None:
        n_out = int(np.max(d["noutputs"])) if "noutputs" in d and len(d["noutputs"]) else 16
        f = {f"motor_{i}": d[f"output[{i}]"] for i in range(n_out) if f"output[{i}]" in d}
        if f:
            add("actuator_outputs", d, f)
            notes.append("actuator_outputs: motor_i as PWM us")
    d = topics.get("actuator_controls_0")
    if d is not None and _has(d, "control[0]", "control[1]", "control[2]", "control[3]"):
        add("actuator_controls_0", d, {"roll_torque_sp": d["control[0]"],
                                       "pitch_torque_sp": d["control[1]"],
                                       "yaw_torque_sp": d["control[2]"],
                                       "thrust_sp": d["control[3]"]})
        notes.append("actuator_controls_0: torque demands normalised -1..1, thrust_sp 0..1")
    if not any(s in streams for s in ("actuator_motors", "actuator_outputs",
                                      "actuator_controls_0")):
        notes.append("no actuator topic (actuator_motors, actuator_outputs, actuator_controls_0)")

    if (d := topic("battery_status")) is not None:
        key = ("voltage_v" if "voltage_v" in d
               else "voltage_filtered_v" if "voltage_filtered_v" in d else None)
        if key:
            add("battery_status", d, {"voltage_v": d[key]})

    if (d := topic("vehicle_local_position")) is not None and _has(d, "z", "vz"):
        add("vehicle_local_position", d, {"altitude_m": -np.asarray(d["z"], float),
                                          "vertical_speed_m_s": d["vz"]})
    if (d := topic("vehicle_local_position_setpoint")) is not None and _has(d, "z", "vz"):
        add("vehicle_local_position_setpoint", d, {"altitude_sp_m": -np.asarray(d["z"], float),
                                                   "vertical_speed_sp_m_s": d["vz"]})

    if not streams:
        raise InputError("ULog has none of the topics rotortune reads "
                         "(vehicle_attitude, setpoints, rates, outputs)"
                         + (f" ({'; '.join(read_notes)})" if read_notes else ""), file=path)
    found = list(streams)
    try:
        cleaned = clean_streams(streams, float(t_start), read_notes, scale=1e-6)
    except InputError as exc:
        raise InputError(exc.message, file=path) from None
    if not cleaned:
        raise InputError(f"ULog has no sample with a plausible timestamp in {', '.join(found)}"
                         f" ({'; '.join(read_notes)})", file=path)
    if getattr(ulog, "dropouts", None):
        lost = sum(d.duration for d in ulog.dropouts)
        notes.append(f"{len(ulog.dropouts)} logging dropouts, {lost} ms lost in all")
    params = {k: float(v) for k, v in ulog.initial_parameters.items()}
    return Log(source=path, format="ulog", streams=cleaned, parameters=params,
               notes=read_notes + notes)


#: PX4 nav_state values whose vertical axis is the pilot's throttle, not a held altitude:
#: MANUAL 0, ACRO 10, STAB 15 (ALTCTL 1, POSCTL 2, the AUTO modes and OFFBOARD hold it)
_PX4_NO_ALTITUDE_HOLD = (0, 10, 15)


def _instances(data_list, notes: list[str]) -> dict[str, dict[str, np.ndarray]]:
    """Topic -> the data of the instance that carries it: the one with the most samples
    whose values are not all zero (instance 0 may be a stub of a few empty samples)."""
    found: dict[str, list] = {}
    for d in data_list:
        if "timestamp" in d.data:
            found.setdefault(d.name, []).append(d)

    def carried(d) -> int:
        vals = [np.asarray(v, float) for k, v in d.data.items() if k != "timestamp"
                and np.asarray(v).dtype.kind in "fiu"]
        if not vals:
            return len(d.data["timestamp"])
        live = np.zeros(len(d.data["timestamp"]), dtype=bool)
        for v in vals:
            live |= np.isfinite(v) & (v != 0)
        return int(live.sum())

    topics = {}
    for name, inst in found.items():
        inst.sort(key=lambda d: d.multi_id)
        best = max(inst, key=carried)  # the first on a tie: instance 0 when all carry alike
        if best.multi_id != 0:
            notes.append(f"{name}: instance {best.multi_id} read ({carried(best)} samples with "
                         f"data; instance 0 has {carried(inst[0])})")
        topics[name] = best.data
    return topics


def _read_notes(ulog, fh: _TrackedFile, size: int, said: str) -> list[str]:
    """Notes on how the file read: damage pyulog skipped, where it stopped, what it printed."""
    notes = []
    if fh.short is not None and fh.stop >= size:
        _, asked, got = fh.short
        tail = got if asked == 3 else got + 3  # cut in a message header, or in its body
        notes.append(f"truncated log: the file ends inside a message, its last {tail} bytes "
                     f"are not read")
    elif fh.stop < size:
        notes.append(f"damaged log: pyulog stopped reading at byte {fh.stop} of {size} "
                     f"(a malformed message); the last {size - fh.stop} bytes are not read")
    if getattr(ulog, "file_corruption", False):
        notes.append("corrupt log: pyulog found damaged messages and skipped them")
    lines = [" ".join(ln.split()) for ln in said.splitlines() if ln.strip()]
    counts: dict[str, int] = {}
    for ln in lines:  # "no subscription found for message id 16165" and the like, once each
        key = re.sub(r"\d+", "#", ln)
        counts[key] = counts.get(key, 0) + 1
    shown = 0
    for ln in dict.fromkeys(lines):
        key = re.sub(r"\d+", "#", ln)
        if key not in counts:
            continue
        n = counts.pop(key)
        if shown < 5:
            notes.append(f"pyulog: {ln}" + (f" (and {n - 1} more like it)" if n > 1 else ""))
        shown += 1
    if shown > 5:
        notes.append(f"pyulog: ... {shown - 5} more kinds of message")
    return notes
