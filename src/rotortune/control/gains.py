"""Gains in any form resolved, once, into the one typed object lower layers take: `Controller`.

A controller section of a vehicle file, a gains file (YAML with a ``controller`` section),
the parameters a vehicle flew (a PX4/ArduPilot parameter file, the parameters in a ULog or
DataFlash log) or a `Controller` already: `resolve_controller` turns each into a validated
`Controller` (``cascade`` loops, or a firmware structure with its parameters by name), and
`rotortune.dynamics.compile.gains_vector` compiles only that.

Examples
--------
>>> from rotortune.airframe.vehicle import load_vehicle
>>> resolve_controller(load_vehicle("kruk"), None).structure
'cascade'
>>> resolve_controller(load_vehicle("kruk"), Controller(structure="px4")).structure
'px4'
"""
from __future__ import annotations

from pathlib import Path

from rotortune.airframe.vehicle import Controller, Vehicle
from rotortune.core.errors import InputError
from rotortune.core.firmware_params import check_names, spec
from rotortune.core.yamlfile import describe, line_of, read_yaml, validate
from rotortune.firmware.files import PARAMETER_SUFFIXES, read_params

#: what a user may give as gains
GainsSource = Controller | str | Path | None


def load_gains(path: str | Path) -> Controller:
    """Read a gains file: a YAML mapping with a ``controller`` section as in vehicle files,
    or the gains a vehicle flew: a PX4/ArduPilot parameter file (``.params``, ``.param``) or
    the parameters in a log (``.ulg``, ``.bin``), in that firmware's structure.

    A parameter file or log carries hundreds of parameters besides the gains (``MAV_*``,
    ``SENS_*``...): only those rotortune tables (`rotortune.core.firmware_params`) are kept. In a
    YAML gains file every parameter name is the user's, and one the firmware has not got is
    an error naming the closest valid name; a NaN or infinite gain is an error everywhere."""
    path = Path(path)
    if path.suffix.lower() in PARAMETER_SUFFIXES:
        firmware, params = read_params(path)
        used = {n: v for n, v in params.items() if spec(firmware, n) is not None}
        return validate(Controller, {"structure": firmware, "params": used}, file=path,
                        describe_error=_param_error)
    doc, root = read_yaml(path, "gains file not found")
    if not isinstance(doc, dict) or "controller" not in doc:
        raise InputError("expected a mapping with a 'controller' section", file=path)
    ctl = validate(Controller, doc["controller"], file=path, root=root, prefix=("controller",))
    if ctl.structure in ("px4", "ardupilot") and ctl.params:
        check_names(ctl.structure, ctl.params, file=path, field_prefix="controller.params.",
                    line=lambda n: line_of(root, ("controller", "params", n)))
    return ctl


def _param_error(err: dict) -> tuple[str, tuple]:
    """A parameter file's value error, located by the parameter's name alone."""

    message, loc = describe(err)
    return message, tuple(loc[1:]) if loc[:1] == ("params",) else loc


def resolve_controller(vehicle: Vehicle, gains: GainsSource) -> Controller:
    """The `Controller` of `gains`: None (the vehicle file's controller section), a
    `Controller`, or a gains file / parameter file / log (`load_gains`)."""
    if gains is None:
        if vehicle.spec.controller is None:
            raise InputError("no gains: the vehicle file has no controller section; give "
                             "--gains", file=vehicle.path, field="controller")
        return vehicle.spec.controller
    if isinstance(gains, Controller):
        return gains
    if isinstance(gains, (str, Path)):
        return load_gains(gains)
    raise TypeError(f"gains are a Controller, a gains file or None, not {type(gains).__name__}")
