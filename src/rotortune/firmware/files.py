"""Firmware parameter files: QGroundControl ``.params``, ArduPilot ``.param``, and logs.

Writes are atomic, with a ``#`` comment header of provenance. `read_params` reads either
format (and Mission Planner's space-separated ``.param``) or the parameters inside a PX4 ULog
or ArduPilot DataFlash log, so the gains a vehicle flew can go back into a simulation.

Examples
--------
>>> import tempfile
>>> from pathlib import Path
>>> print(params_text("px4", {"MC_ROLLRATE_P": 0.15, "CA_ROTOR_COUNT": 8}, ["tuned"]), end="")
# tuned
# Onboard parameters for Vehicle 1
#
# Stack: PX4
#
# Vehicle-Id Component-Id Name Value Type
1   1   CA_ROTOR_COUNT  8       6
1   1   MC_ROLLRATE_P   0.15    9
>>> with tempfile.TemporaryDirectory() as tmp:
...     path = write_params(Path(tmp) / "kruk.param", "ardupilot", {"ATC_RAT_RLL_P": 0.135})
...     print(path.read_text(), read_params(path))
...     _ = path.write_text("ATC_RAT_RLL_P 0.12\\nATC_RAT_PIT_P\\n")  # Mission Planner style
...     try:
...         read_params(path)
...     except InputError as exc:
...         print(exc)
ATC_RAT_RLL_P,0.135
 ('ardupilot', {'ATC_RAT_RLL_P': 0.135})
/...kruk.param:2: expected 'NAME,VALUE', 'NAME VALUE' or QGroundControl's
'1<TAB>1<TAB>NAME<TAB>VALUE<TAB>TYPE', got 1 fields: 'ATC_RAT_PIT_P'
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from rotortune.core.errors import InputError
from rotortune.core.files import write_text_atomic
from rotortune.core.firmware_params import FIRMWARES, Firmware, param_type, spec
from rotortune.logs import read_log

QGC_REAL32, QGC_INT32 = 9, 6  # MAV_PARAM_TYPE
LOG_SUFFIXES = (".ulg", ".bin", ".log")
#: what `read_params` reads: parameter files and logs
PARAMETER_SUFFIXES = (".params", ".param", ".parm") + LOG_SUFFIXES


def _number(value: float, kind: str) -> str:
    return str(round(value)) if kind == "int" else repr(float(value))


def params_text(firmware: str, params: dict[str, float], header: list[str] | None = None,
                *, style: str | None = None) -> str:
    """The text of a parameter file.

    ``style`` ``"qgc"`` (default for PX4): ``1<TAB>1<TAB>NAME<TAB>VALUE<TAB>TYPE`` lines after
    ``# Vehicle-Id Component-Id Name Value Type``, TYPE 9 for floats and 6 for integers;
    ``"ardupilot"`` (default for ArduPilot): ``NAME,VALUE`` lines. Names sorted; `header`
    lines become ``#`` comments.
    """
    style = style or ("qgc" if firmware == "px4" else "ardupilot")
    lines = [f"# {h}" if h else "#" for h in (header or [])]
    if style == "qgc":
        lines += ["# Onboard parameters for Vehicle 1", "#",
                  f"# Stack: {'PX4' if firmware == 'px4' else 'ArduPilot'}", "#",
                  "# Vehicle-Id Component-Id Name Value Type"]
    for name in sorted(params):
        kind = param_type(firmware, name)
        value = _number(params[name], kind)
        if style == "qgc":
            code = QGC_INT32 if kind == "int" else QGC_REAL32
            lines.append(f"1\t1\t{name}\t{value}\t{code}")
        else:
            lines.append(f"{name},{value}")
    return "\n".join(lines) + "\n"


def write_params(path: str | Path, firmware: str, params: dict[str, float],
                 header: list[str] | None = None, *, style: str | None = None) -> Path:
    """Write a parameter file atomically (see `params_text` for the formats)."""
    return write_text_atomic(path, params_text(firmware, params, header, style=style))


def _guess_firmware(names, stack: str | None, style: str) -> Firmware:
    if stack:
        return "ardupilot" if "ardu" in stack.lower() else "px4"
    hits = {fw: sum(spec(fw, n) is not None for n in names) for fw in FIRMWARES}
    if hits["px4"] != hits["ardupilot"]:
        return max(hits, key=hits.__getitem__)
    prefixes: dict[Firmware, tuple[str, ...]] = {
        "px4": ("MC_", "MPC_", "CA_", "IMU_", "SYS_", "COM_", "EKF2_"),
        "ardupilot": ("ATC_", "PSC_", "MOT_", "INS_", "SERVO", "FRAME_", "ARMING_")}
    count = {fw: sum(n.startswith(p) for n in names) for fw, p in prefixes.items()}
    if count["px4"] != count["ardupilot"]:
        return max(count, key=count.__getitem__)
    return "px4" if style == "qgc" else "ardupilot"


def read_params(path: str | Path) -> tuple[Firmware, dict[str, float]]:
    """Read parameters from a ``.params``/``.param`` file or a flight log.

    Formats are recognised by content: QGroundControl's tab-separated five columns,
    ArduPilot's ``NAME,VALUE`` and Mission Planner's ``NAME VALUE``; ``#`` starts a comment.
    ``.ulg`` and ``.bin`` files are read as logs (`params_from_log`).

    Returns
    -------
    firmware : {"px4", "ardupilot"}
        From the file's ``# Stack:`` line, else from which firmware's names it holds.
    params : dict of str -> float

    Raises
    ------
    InputError
        Naming the file and line of a line that is none of the formats or has no number.
    """
    path = Path(path)
    if path.suffix.lower() in LOG_SUFFIXES:
        return params_from_log(read_log(path))
    try:
        text = path.read_text(encoding="utf-8-sig")
    except FileNotFoundError:
        raise InputError("parameter file not found", file=path) from None
    except UnicodeDecodeError:
        raise InputError("not a text parameter file (.params, .param) or a .ulg/.bin log",
                         file=path) from None
    params: dict[str, float] = {}
    stack, style = None, None
    for k, raw in enumerate(text.splitlines(), start=1):
        line = raw.strip()
        if line.startswith("#"):
            if line.lower().startswith("# stack:"):
                stack = line.split(":", 1)[1].strip() or None
            continue
        if not line:
            continue
        fields = line.split("\t") if "\t" in line else (
            line.split(",") if "," in line else line.split())
        fields = [f.strip() for f in fields]
        if len(fields) == 5:
            style, name, value = "qgc", fields[2], fields[3]
        elif len(fields) == 2:
            style, name, value = style or "ardupilot", fields[0], fields[1]
        else:
            raise InputError(f"expected 'NAME,VALUE', 'NAME VALUE' or QGroundControl's "
                             f"'1<TAB>1<TAB>NAME<TAB>VALUE<TAB>TYPE', got {len(fields)} "
                             f"fields: {raw!r}", file=path, line=k)
        try:
            params[name] = float(value)
        except ValueError:
            raise InputError(f"value of {name} is not a number: {value!r}", file=path,
                             line=k, field=name) from None
    if not params:
        raise InputError("no parameters in the file", file=path)
    return _guess_firmware(params, stack, style or "ardupilot"), params


def params_from_log(log) -> tuple[Firmware, dict[str, float]]:
    """Firmware and parameters of a `rotortune.logs.Log` (PX4 ULog or ArduPilot DataFlash).

    Logs store parameters as 32-bit floats; values come back at float32's shortest decimal
    form (0.14, not 0.14000000059604645).
    """
    by_format: dict[str, Firmware] = {"ulog": "px4", "dataflash": "ardupilot"}
    firmware = by_format.get(log.format)
    if firmware is None:
        raise InputError(f"a {log.format} log carries no firmware parameters", file=log.source)
    if not log.parameters:
        raise InputError("the log holds no parameters", file=log.source)
    return firmware, {k: float(str(np.float32(v))) for k, v in sorted(log.parameters.items())}
