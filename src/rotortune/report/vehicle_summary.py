"""The vehicle summary as a `Section`: thrust, hover duties, allocation and authority.

Built from `VehicleSummary.to_dict()` (what ``rotortune vehicle show --json`` prints and the
demo writes to ``vehicle-summary.json``), for ``vehicle show``, the demo and the report.
"""
from __future__ import annotations

from rotortune.report.summary import Column, Line, Notes, Section, Table, code, mark, num, strong


def _duty(unit: dict) -> str:
    return "/".join(f"{v:.3f}" for v in unit["hover_duty"]) + (
        " (extrapolated)" if unit["extrapolated"] else "")


def _authority(point: dict, axis: str) -> str:
    x = point["authority_nm"][axis]
    return "n/a" if x["negative"] is None else f"{x['negative']:+.2f} / {x['positive']:+.2f}"


def _battery_table(full: dict, empty: dict) -> Table:
    rows: list[list] = [
        ["battery voltage [V]", num(full["voltage_v"], "g"), num(empty["voltage_v"], "g")],
        ["max thrust [N]", num(full["max_thrust_n"], ".1f"), num(empty["max_thrust_n"], ".1f")],
        ["max thrust [kgf]", num(full["max_thrust_kgf"], ".2f"),
         num(empty["max_thrust_kgf"], ".2f")],
        ["thrust / weight", num(full["thrust_to_weight"], ".2f"),
         num(empty["thrust_to_weight"], ".2f")],
        ["can hover", mark(full["can_hover"], no="no"), mark(empty["can_hover"], no="no")]]
    rows += [[f"{axis} authority at hover [N·m]", _authority(full, axis), _authority(empty, axis)]
             for axis in ("roll", "pitch", "yaw")]
    return Table(["", Column("full", True), Column("empty", True)], rows,
                 title="At full and empty battery")


def _hz(unit: dict, key: str) -> str:
    hz = unit.get(key)
    return "-" if not hz else "/".join(f"{v:.0f}" for v in hz)


def _units_table(d: dict) -> Table:
    full, empty = d["battery_full"], d["battery_empty"]
    rows = [[spec["name"], spec["kind"], ",".join(map(str, spec["motors"])),
             ",".join(spec["spin"]), ", ".join(f"{v:+.3f}" for v in spec["arm_m"]),
             num(a["hover_thrust_n"], ".2f"), num(a["max_thrust_n"], ".2f"), _duty(a), _duty(b),
             _hz(a, "hover_rotor_hz"), _hz(a, "blade_pass_hz")]
            for spec, a, b in zip(d["units"], full["units"], empty["units"])]
    names = ["unit", "kind", "motors", "spin", "arm from CoM [m]", "hover thrust [N]",
             "max thrust [N]", "hover duty full", "hover duty empty", "rotor at hover [Hz]",
             "blade pass [Hz]"]
    return Table([Column(n, k >= 5) for k, n in enumerate(names)], rows,
                 title="Units at hover")


def _effectiveness_table(full: dict) -> Table:
    eff = full["effectiveness"]
    cols = [Column("row")]
    for c in eff["columns"]:
        name, _, what = c.partition(".")
        cols.append(Column(f"{name} {'T' if what == 'thrust_n' else 'Q'}", numeric=True))
    return Table(cols, [[name, *(f"{v:+.3f}" for v in row)]
                        for name, row in zip(eff["rows"], eff["matrix"])],
                 title="effectiveness matrix at full battery: wrench per unit thrust (T, N) "
                       "and per coaxial net torque (Q, N·m)")


def vehicle_section(d: dict) -> Section:
    """The vehicle summary `d` (`VehicleSummary.to_dict()`) as a `Section`.

    Parameters
    ----------
    d : dict
        Holds ``name``, ``mass_kg``, ``motors``, ``units``, ``file``, ``battery_full`` and
        ``battery_empty``; ``inertia_kgm2`` and ``warnings`` when known.

    Returns
    -------
    Section
        Titled "vehicle: NAME": a line of mass and units, the inertia, the table at full
        and empty battery, the units at hover, the effectiveness matrix and the warnings.

    Examples
    --------
    >>> from rotortune.airframe.effectiveness import summarize
    >>> from rotortune.airframe.vehicle import load_vehicle
    >>> s = vehicle_section(summarize(load_vehicle("kruk")).to_dict())
    >>> s.title, s.blocks[0].plain()
    ('vehicle: Kruk', 'Kruk: 7.9 kg, 8 motors in 6 units (file .../kruk/vehicle.yaml)')
    >>> battery = s.blocks[2]
    >>> battery.title, [c.plain() for c in battery.rows[3]]
    ('At full and empty battery', ['thrust / weight', '2.30', '1.63'])
    """
    s = Section(f"vehicle: {d['name']}")
    s.add(Line(strong(d["name"]), f": {num(d['mass_kg'])} kg, {d['motors']} motors in "
               f"{len(d['units'])} units (file ", code(d["file"]), ")"))
    inertia = d.get("inertia_kgm2")
    if inertia:
        s.add(Table(["", *(Column(a, True) for a in "xyz")],
                    [[n, *(num(v) for v in row)] for n, row in zip("xyz", inertia)],
                    title="Inertia about the centre of mass [kg·m²], body FRD"))
    full, empty = d["battery_full"], d["battery_empty"]
    s.add(_battery_table(full, empty), _units_table(d), _effectiveness_table(full),
          Notes(list(d.get("warnings") or []), kind="warning"))
    return s


__all__ = ["vehicle_section"]
