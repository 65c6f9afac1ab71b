"""``rotortune export``: a tuned gains file plus the vehicle's derived parameters, checked,
as the firmware's parameter file.

Examples
--------
>>> import tempfile
>>> from pathlib import Path
>>> from rotortune.firmware.files import read_params
>>> with tempfile.TemporaryDirectory() as tmp:
...     gains = Path(tmp) / "tuned.yaml"
...     _ = gains.write_text("controller:\\n  structure: px4\\n"
...                          "  params: {MC_ROLLRATE_P: 0.12, MC_ROLL_P: 6.0}\\n")
...     e = export(gains, "px4", vehicle="falcon-v5")
...     firmware, written = read_params(e.path)
...     print(e.path.name, firmware, len(written), e.warnings)
tuned.params px4 87 []
>>> written["MC_ROLLRATE_P"], written["CA_ROTOR_COUNT"], round(written["MPC_THR_HOVER"], 3)
(0.12, 8.0, 0.468)

A gain outside the firmware's documented range is refused, or clamped on request:

>>> with tempfile.TemporaryDirectory() as tmp:
...     gains = Path(tmp) / "tuned.yaml"
...     _ = gains.write_text("controller:\\n  structure: px4\\n  params: {MC_ROLLRATE_P: 9.0}\\n")
...     try:
...         export(gains, "px4", vehicle="falcon-v5")
...     except InputError as exc:
...         print(exc)
...     e = export(gains, "px4", vehicle="falcon-v5", clamp=True)
/...tuned.yaml, field 'MC_ROLLRATE_P': MC_ROLLRATE_P = 9 is outside the documented range
[0.01, 0.5] (...); fix it or export with --clamp
>>> e.params["MC_ROLLRATE_P"], e.warnings
(0.5, ['MC_ROLLRATE_P = 9 clamped to 0.5 (range [0.01, 0.5])'])
"""
from __future__ import annotations

import hashlib
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Literal, cast

from rotortune._version import __version__
from rotortune.airframe.vehicle import Controller, Vehicle, load_vehicle
from rotortune.control.gains import load_gains
from rotortune.control.structures import output_coupling
from rotortune.core.errors import InputError
from rotortune.core.files import write_text_atomic
from rotortune.core.firmware_params import check, checked_firmware
from rotortune.core.yamlfile import read_yaml
from rotortune.dynamics.compile import gains_vector
from rotortune.firmware.derive import Derived, derive
from rotortune.firmware.files import write_params
from rotortune.firmware.rotors import reference_voltage
from rotortune.sim.run import compiled

SUFFIX = {"px4": ".params", "ardupilot": ".param"}


@dataclass(frozen=True)
class Export:
    """What `export` wrote.

    Attributes
    ----------
    firmware : str
    params : dict
        Everything written: derived vehicle parameters merged with the gains, checked.
    derived : Derived
    path : Path
    script : Path or None
        The ArduPilot scripting-matrix Lua script, written beside the file when needed.
    warnings : list of str
    coupling : list of str
        What the firmware's mix leaves coupled on the real vehicle at hover: per roll, pitch
        and yaw command, the torque it makes about the other axes (`mix_coupling`).
    """

    firmware: str
    params: dict[str, float]
    derived: Derived
    path: Path
    script: Path | None
    warnings: list[str] = field(default_factory=list)
    coupling: list[str] = field(default_factory=list)

    def to_dict(self) -> dict:
        return {"firmware": self.firmware, "file": str(self.path),
                "script": None if self.script is None else str(self.script),
                "params": dict(self.params), "derived": self.derived.to_dict(),
                "warnings": list(self.warnings), "coupling": list(self.coupling)}


def mix_coupling(vehicle: Vehicle, firmware: str, params: dict[str, float],
                 threshold: float = 0.02) -> list[str]:
    """The cross-coupling of a firmware's mix on the real vehicle at hover (reference
    voltage): for each roll, pitch and yaw command, the torque about the other axes per unit
    of command, where it exceeds `threshold` of the commanded axis' own torque.

    Examples
    --------
    >>> from rotortune.airframe.vehicle import load_vehicle
    >>> mix_coupling(load_vehicle("falcon-v5"), "px4", {})  # symmetric: nothing coupled
    []
    >>> mix_coupling(load_vehicle("kruk"), "px4", {})
    ['yaw command: 3.1 N·m of yaw per unit, with -0.0772 N·m of roll (2 %), -0.383 N·m of
    pitch (12 %)']
    """

    structure = cast(Literal["px4", "ardupilot"], checked_firmware(firmware))
    g = gains_vector(Controller(structure=structure, params=params), vehicle)
    m = output_coupling(compiled(vehicle), g, reference_voltage(vehicle))
    axes = ("roll", "pitch", "yaw")
    out = []
    for a, axis in enumerate(axes):
        own = abs(m[a, a])
        others = [f"{m[b, a]:+.3g} N·m of {axes[b]} ({100 * abs(m[b, a]) / own:.0f} %)"
                  for b in range(3) if b != a and own > 0 and abs(m[b, a]) > threshold * own]
        if others:
            out.append(f"{axis} command: {own:.3g} N·m of {axis} per unit, with "
                       + ", ".join(o.lstrip("+") if o.startswith("+") else o for o in others))
    return out


def _sha256(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def _vehicle_of(gains: Path, doc: dict, vehicle) -> tuple[Vehicle, list[str]]:
    if vehicle is not None:
        return (vehicle if isinstance(vehicle, Vehicle) else load_vehicle(vehicle)), []
    prov = (doc.get("provenance") or {}).get("vehicle") or {}
    file = prov.get("file")
    if not file:
        raise InputError("the gains file names no vehicle (provenance.vehicle.file): give "
                         "--vehicle", file=gains)
    path = Path(file) if Path(file).is_absolute() else gains.parent / file
    if not path.exists():
        raise InputError(f"the vehicle the gains were tuned for, {file}, is not there: give "
                         "--vehicle", file=gains, field="provenance.vehicle.file")
    v = load_vehicle(path)
    warn = []
    if prov.get("sha256") and prov["sha256"] != _sha256(path):
        warn.append(f"vehicle file {path} changed since tuning (sha256 differs)")
    return v, warn


def export(gains: str | Path, firmware: str, *, vehicle=None, out: str | Path | None = None,
           clamp: bool = False) -> Export:
    """Write the firmware parameter file of a gains file tuned in the firmware's structure.

    Parameters
    ----------
    gains : path
        Gains file with ``controller.structure`` ``px4`` or ``ardupilot`` and its ``params``.
    firmware : {"px4", "ardupilot"}
    vehicle : path, bundled name or Vehicle, optional
        Default: the gains file's ``provenance.vehicle.file``.
    out : path, optional
        Default: the gains file with suffix ``.params`` (PX4) or ``.param`` (ArduPilot).
    clamp : bool
        Clamp values outside the documented ranges (with warnings) instead of refusing.

    Raises
    ------
    InputError
        A cascade gains file (its SI gains mean nothing to a firmware), a structure of the
        other firmware, no vehicle, or a value outside its documented range.
    """

    firmware = checked_firmware(firmware)
    gains = Path(gains)
    controller = load_gains(gains)
    doc, _ = read_yaml(gains, "gains file not found")
    if controller.structure == "cascade":
        raise InputError(f"these gains are for rotortune's cascade structure (SI torques), "
                         f"which {firmware} does not run: tune with the {firmware} structure "
                         f"(controller.structure: {firmware}) and export that gains file",
                         file=gains, field="controller.structure")
    if controller.structure != firmware:
        raise InputError(f"these gains are {controller.structure} parameters; export them "
                         f"with --format {controller.structure}", file=gains,
                         field="controller.structure")
    v, warnings = _vehicle_of(gains, doc, vehicle)
    tuned = dict(controller.params or {})
    derived = derive(v, firmware, tuned)
    merged = dict(derived.params)
    for name, value in tuned.items():
        if name in merged and abs(merged[name] - value) > 1e-9 * max(1.0, abs(value)):
            warnings.append(f"{name}: the gains file's {value:g} replaces the derived "
                            f"{merged[name]:g}")
        merged[name] = value
    merged, check_warnings = check(firmware, merged, clamp=clamp, source=gains)
    warnings += check_warnings
    target = Path(out) if out is not None else gains.with_suffix(SUFFIX[firmware])

    header = [f"rotortune {__version__} export for {firmware}: {v.name}",
              f"created {datetime.now(UTC).isoformat(timespec='seconds')}",
              f"gains {gains} sha256 {_sha256(gains)}",
              f"vehicle {v.path} sha256 {_sha256(v.path)}",
              *derived.notes, *warnings]
    coupling = mix_coupling(v, firmware, merged)
    header += [f"mix cross-coupling at hover: {c}" for c in coupling]
    path = write_params(target, firmware, merged, header)
    script = None
    if derived.script is not None:
        script = write_text_atomic(target.with_name(target.stem + "-motors.lua"),
                                   derived.script)
    return Export(firmware, merged, derived, path, script, warnings, coupling)
