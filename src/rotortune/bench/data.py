"""Bench recordings turned into the steady-state points a unit model is fitted to.

`load_bench` reads one or several files (several batteries, several runs), converts ESC
signals to duty, drops the rows of runs that broke off (ESC cut-out, supply current limit,
saturated load cell), removes a tare offset, and combines everything into one `BenchData`.
"""
from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Literal

import numpy as np

from rotortune.bench.table import BenchTable, ColumnMap, read_bench_file
from rotortune.core.errors import InputError

Kind = Literal["single", "coaxial"]


@dataclass(frozen=True)
class BenchData:
    """Steady-state bench points of one propulsion unit, SI units.

    Attributes
    ----------
    kind : {"single", "coaxial"}
    duty : ndarray, shape (n, 1) or (n, 2)
        Duty cycle in [0, 1] of each motor (coaxial: upper, lower).
    voltage_v, thrust_n : ndarray, shape (n,)
        Supply voltage and thrust (positive along the thrust axis).
    torque_nm, current_a : ndarray, shape (n,), or None
        Reaction torque (single: positive, it opposes the propeller; coaxial: net, positive
        when it opposes the upper rotor) and supply current, where the bench measured them.
    run : ndarray of int, shape (n,)
        Index into `sources` of the file each row came from.
    lines : ndarray of int, shape (n,)
        Line of each row in its file.
    sources : tuple of str
    assumptions : tuple of str
        Everything found, assumed or dropped on the way, per file.
    rpm : ndarray, shape (n,), or None
        Rotor speed where every file recorded one (the electrical speed, else the optical);
        a coaxial bench's one speed sensor sees one of its rotors. Not fitted: it tells when
        a rotor turns (`rotortune.bench.start`).
    """

    kind: Kind
    duty: np.ndarray
    voltage_v: np.ndarray
    thrust_n: np.ndarray
    torque_nm: np.ndarray | None
    current_a: np.ndarray | None
    run: np.ndarray
    lines: np.ndarray
    sources: tuple[str, ...]
    assumptions: tuple[str, ...]
    rpm: np.ndarray | None = None

    def __len__(self) -> int:
        return len(self.thrust_n)

    @property
    def n_motors(self) -> int:
        """1 for a single unit, 2 for a coaxial one."""
        return self.duty.shape[1]

    def inputs(self) -> np.ndarray:
        """Model inputs, shape (n, n_motors + 1): the duties then the voltage."""
        return np.column_stack([self.duty, self.voltage_v])

    def outputs(self) -> dict[str, np.ndarray]:
        """The measured outputs present: ``thrust_n`` and, if measured, torque and current."""
        out = {"thrust_n": self.thrust_n}
        if self.torque_nm is not None:
            out["torque_nm"] = self.torque_nm
        if self.current_a is not None:
            out["current_a"] = self.current_a
        return out

    def voltage_levels(self) -> tuple[np.ndarray, np.ndarray]:
        """Group rows into battery voltage levels.

        Rows are sorted by voltage and split where consecutive voltages differ by more than
        max(0.3 V, 4 %); the sag within one run stays inside one level.

        Returns
        -------
        level : ndarray of int, shape (n,)
            Level index of every row, in increasing voltage.
        level_v : ndarray
            Median voltage of each level.
        """
        order = np.argsort(self.voltage_v)
        v = self.voltage_v[order]
        gaps = np.diff(v) > np.maximum(0.3, 0.04 * v[1:])
        sorted_level = np.concatenate([[0], np.cumsum(gaps)])
        level = np.empty(len(v), dtype=int)
        level[order] = sorted_level
        level_v = np.array([np.median(self.voltage_v[level == k])
                            for k in range(sorted_level[-1] + 1)])
        return level, level_v

    def select(self, mask: np.ndarray) -> BenchData:
        """The rows where `mask` is true."""
        pick = lambda a: None if a is None else a[mask]  # noqa: E731
        return replace(self, duty=self.duty[mask], voltage_v=self.voltage_v[mask],
                       thrust_n=self.thrust_n[mask], torque_nm=pick(self.torque_nm),
                       current_a=pick(self.current_a), run=self.run[mask],
                       lines=self.lines[mask], rpm=pick(self.rpm))


def load_bench(
    paths: str | Path | Sequence[str | Path],
    *,
    kind: Kind | None = None,
    pwm_us: tuple[float, float] | None = None,
    columns: ColumnMap | None = None,
    settle_s: float = 0.5,
    torque_per_thrust: float | None = None,
    motor_poles: int | None = None,
) -> BenchData:
    """Read bench files of one unit and combine them into fit-ready `BenchData`.

    Parameters
    ----------
    paths : path or sequence of paths
        One file per battery voltage or run; all must be of the same unit.
    kind : {"single", "coaxial"}, optional
        Checked against the files (a coaxial recording has two ESC signals); detected if None.
    pwm_us : (float, float), optional
        ESC signal of duty 0 and duty 1, microseconds. None: 1000-2000 us, or inferred from
        the data when they are consistently beyond 2000 us (`infer_pwm_range`, noted).
    columns : ColumnMap, optional
        Column mapping for files that are not Tyto/RCbenchmark exports.
    settle_s : float
        In step tests sampled several times per step, samples this soon after a step are
        transients and are dropped.
    torque_per_thrust : float, optional
        For files without a torque column: each rotor's reaction torque per thrust (N·m per
        N, i.e. m), an assumption the fit then carries (`_assumed_torque`). Without it and
        without a torque column, the data have no torque and a warning says so.
    motor_poles : int, optional
        The motor's magnet poles, where the speed column is electrical rpm (ESC telemetry's
        eRPM, a sensor on a motor phase): the rotor turns at rpm / (poles / 2). Without it
        the column is taken as the rotor's own speed (RCbenchmark's software has already
        divided by the poles set in it), and a speed no propeller turns at (above
        `MAX_ROTOR_RPM`) is refused with a pointer to this.

    Raises
    ------
    InputError
        Unreadable files, a signal outside the PWM range, a missing voltage, mixed kinds.

    Examples
    --------
    >>> from rotortune.pipeline.reference import reference_folder
    >>> bench = reference_folder("kruk") / "bench"
    >>> data = load_bench(sorted(bench.glob("single_*.csv")))  # three battery voltages
    >>> data.kind, len(data), data.inputs().shape, sorted(data.outputs())
    ('single', 63, (63, 2), ['current_a', 'thrust_n', 'torque_nm'])
    >>> data.voltage_levels()[1].round(2)
    array([20.96, 23.06, 25.15])
    >>> load_bench(sorted(bench.glob("coaxial_*.csv"))).duty.shape  # upper, lower
    (243, 2)
    >>> try:
    ...     load_bench(bench / "single_25.2v.csv", kind="coaxial")
    ... except InputError as exc:
    ...     print(exc)
    /...single_25.2v.csv: --kind coaxial needs two ESC signals (upper, lower); the file(s) have one
    """
    if isinstance(paths, (str, Path)):
        paths = [paths]
    if not paths:
        raise InputError("no bench files given")
    if pwm_us is not None:
        lo, hi = pwm_us
        if not hi > lo:
            raise InputError(f"PWM range {lo}-{hi} us: max must exceed min", field="pwm_us")
    if torque_per_thrust is not None and not (np.isfinite(torque_per_thrust)
                                              and torque_per_thrust > 0):
        raise InputError(f"{torque_per_thrust:g}: the reaction torque per thrust must be "
                         "positive (N·m per N, typically 0.01-0.03)",
                         parameter="torque_per_thrust")
    if motor_poles is not None and not (isinstance(motor_poles, int) and motor_poles >= 2
                                        and motor_poles % 2 == 0):
        raise InputError(f"{motor_poles}: a motor has an even number of magnet poles, 2 or "
                         "more (e.g. 14 for a 12N14P motor)", parameter="motor_poles")
    tables = [read_bench_file(p, columns) for p in paths]
    range_notes: list[str] = []
    why_not = ""
    if pwm_us is None:
        inferred, why_not = infer_pwm_range(tables)
        if inferred is not None:
            pwm_us = inferred
            range_notes.append(why_not)
            why_not = ""
        else:
            pwm_us = (1000.0, 2000.0)
    parts = []
    for i, table in enumerate(tables):
        parts.append(_clean(table, i, pwm_us, settle_s, why_not, torque_per_thrust))
    kinds = {k for k, *_ in parts}
    if len(kinds) > 1:
        raise InputError("files mix single-unit (one ESC signal) and coaxial (two ESC "
                         "signals) recordings: fit each unit from its own files")
    found = kinds.pop()
    if kind is not None and kind != found:
        want = "two ESC signals (upper, lower)" if kind == "coaxial" else "one ESC signal"
        raise InputError(f"--kind {kind} needs {want}; the file(s) have "
                         f"{'two' if found == 'coaxial' else 'one'}", file=str(paths[0]))
    cat = lambda name: np.concatenate([p[1][name] for p in parts])  # noqa: E731
    has = lambda name: all(p[1].get(name) is not None for p in parts)  # noqa: E731
    assumptions = range_notes + [f"{Path(t).name}: {a}" for _, _, notes, t in parts
                                 for a in notes]
    for name in ("torque_nm", "current_a"):
        present = [p[1].get(name) is not None for p in parts]
        if any(present) and not all(present):
            assumptions.append(f"{name} missing in some files: not fitted")
    if not all(p[1].get("torque_nm") is not None for p in parts):
        assumptions.append(NO_TORQUE_WARNING)
    data = BenchData(
        kind=found, duty=cat("duty"), voltage_v=cat("voltage_v"), thrust_n=cat("thrust_n"),
        torque_nm=cat("torque_nm") if has("torque_nm") else None,
        current_a=cat("current_a") if has("current_a") else None,
        run=cat("run"), lines=cat("lines"), sources=tuple(str(p) for p in paths),
        assumptions=tuple(assumptions), rpm=cat("rpm") if has("rpm") else None,
    )
    if len(data) == 0:
        raise InputError("no usable rows left after cleaning", file=str(paths[0]))
    if data.rpm is not None:
        data = _rotor_rpm(data, motor_poles)
    if found == "coaxial" and data.torque_nm is not None:
        data = _coaxial_torque_sign(data)
    return data


#: faster than any propeller of a multirotor turns (small 2-inch props reach ~50,000 rpm): a
#: speed column beyond it is electrical rpm
MAX_ROTOR_RPM = 60000.0


def _rotor_rpm(data: BenchData, motor_poles: int | None) -> BenchData:
    """The rotor's speed from the speed column: electrical rpm divided by the pole pairs
    where `motor_poles` is given (noted); refused where it is beyond any propeller."""
    rpm = data.rpm
    assert rpm is not None
    notes = list(data.assumptions)
    if motor_poles is not None:
        rpm = rpm / (motor_poles / 2)
        notes.append(f"speed column read as electrical rpm: divided by {motor_poles // 2} "
                     f"pole pairs ({motor_poles} poles) for the rotor's speed")
    top = float(np.nanmax(rpm)) if rpm.size else 0.0
    if top > MAX_ROTOR_RPM:
        hint = ("more poles than given?" if motor_poles is not None else
                "electrical rpm (ESC telemetry, a phase sensor)? give --motor-poles N")
        raise InputError(f"the speed column reaches {top:.0f} rpm, beyond any propeller "
                         f"({MAX_ROTOR_RPM:.0f}): {hint}", file=data.sources[0])
    return replace(data, rpm=rpm, assumptions=tuple(notes))


def _clean(table: BenchTable, run: int, pwm_us, settle_s: float, why_not: str = "",
           torque_per_thrust: float | None = None):
    """One file -> (kind, columns, notes, path) with bad rows dropped."""
    c = table.columns
    notes = list(table.notes)
    path = table.path
    duties = [_duty(table, "esc_us", "duty", pwm_us, why_not)]
    if table.coaxial:
        duties.append(_duty(table, "esc_lower_us", "duty_lower", pwm_us, why_not))
    duty = np.column_stack(duties)
    if "voltage_v" not in c:
        raise InputError("missing column: expected 'Voltage (V)'; the (duty, voltage) unit "
                         "models need the supply voltage", file=path,
                         line=table.header_line)
    _lower_motor(table, duty, notes)
    _degenerate(table, duty, notes)
    cols: dict[str, np.ndarray | None] = {
            "duty": duty, "voltage_v": c["voltage_v"], "thrust_n": c["thrust_n"].copy(),
            "torque_nm": c["torque_nm"].copy() if "torque_nm" in c else None,
            "current_a": c.get("current_a"), "lines": table.lines,
            "rpm": c.get("rpm", c.get("rpm_optical")),
            "time_s": c.get("time_s", np.arange(len(table), dtype=float))}
    if torque_per_thrust is not None:
        cols["torque_nm"] = _assumed_torque(table, cols, torque_per_thrust, notes)
    keep = np.ones(len(table), dtype=bool)
    keep &= _settled(cols, settle_s, notes)
    keep &= _tare(cols, notes)
    keep &= _saturated(cols, "thrust_n", notes) & _saturated(cols, "torque_nm", notes)
    _mixed_units(table, cols, keep)
    keep &= _broke_off(cols, keep, notes)
    _thrust_rises(table, cols, keep, notes)
    out = {k: (None if v is None else v[keep]) for k, v in cols.items()}
    out["run"] = np.full(int(keep.sum()), run)
    kind = "coaxial" if table.coaxial else "single"
    return kind, out, notes, path


#: appended to the assumptions of bench data without a torque column (and no
#: ``torque_per_thrust``): what the vehicle then does with the unit.
NO_TORQUE_WARNING = (
    "warning: no torque column: the unit's reaction torque, and so the yaw authority it "
    "gives, is unknown; a model without torque gives zero reaction torque wherever the "
    "vehicle uses it (no yaw from this unit's drag torque; a coaxial unit's net torque range "
    "reads as zero). Supply it with --torque-per-thrust K (each rotor's reaction torque per "
    "thrust, N·m per N: from the propeller's data, or the torque/thrust ratio of a run of "
    "the same motor and propeller on a stand with a torque cell)")


def infer_pwm_range(tables: Sequence[BenchTable]) -> tuple[tuple[float, float] | None, str]:
    """The PWM range when the ESC signals are *consistently* beyond 2000 us.

    Consistently means all of: three or more rows (over all files) beyond 2000 us, so one or
    two stray cells are refused as corrupt; no signal below 1000 us; the highest signal at or
    below 2500 us; every file that goes beyond 2000 us ending within 1 % of the same highest
    signal (one range for the unit); and in each of those files the thrust at its highest
    signal above the thrust at its highest signal at or below 2000 us by 2 % or more (the
    ESC still responds there: a flat thrust is an ESC that saturates at 2000 us). The range
    is then 1000 us to that highest signal: duty 1 at the highest signal recorded.

    Returns
    -------
    range : (float, float) or None
        None when the data stay within 1000-2000 us or are not consistently beyond.
    note : str
        The note of the inferred range, or why it was not inferred ("" when not beyond).

    Examples
    --------
    >>> import numpy as np
    >>> from rotortune.bench.table import BenchTable
    >>> us = np.array([1000.0, 1400, 1800, 2000, 2100, 2200, 2200])
    >>> t = BenchTable("sweep.csv", {"esc_us": us, "thrust_n": (us - 1000) / 100}, np.arange(7))
    >>> infer_pwm_range([t])[0]
    (1000.0, 2200.0)
    """
    def signals(t: BenchTable) -> np.ndarray | None:
        cols = [t.columns[c] for c in ("esc_us", "esc_lower_us") if c in t.columns]
        return np.column_stack(cols).max(axis=1) if cols else None

    drives: list[tuple[BenchTable, np.ndarray]] = []
    for t in tables:
        sig = signals(t)
        if sig is not None:
            drives.append((t, sig))
    n_beyond = sum(int(np.sum(s > 2000.5)) for _, s in drives)
    if n_beyond == 0:
        return None, ""
    head = "the range was not inferred from the data"
    if n_beyond < 3:
        return None, (f"{head}: only {n_beyond} row{'s' if n_beyond > 1 else ''} beyond 2000 us "
                      "(three or more make a sweep; fewer are stray cells)")
    low = min(float(np.min(t.columns[c])) for t, _ in drives
              for c in ("esc_us", "esc_lower_us") if c in t.columns)
    if low < 999.5:
        return None, f"{head}: the signal also goes below 1000 us ({low:g} us)"
    top = max(float(s.max()) for _, s in drives)
    if top > 2500.5:
        return None, f"{head}: {top:g} us is beyond 2500 us, past any ESC's range"
    for t, s in drives:
        if not np.any(s > 2000.5):
            continue
        name = Path(t.path).name
        if s.max() < 0.99 * top:
            return None, (f"{head}: the files end at different signals ({s.max():g} us in "
                          f"{name}, {top:g} us in another)")
        below = s <= 2000.5
        if not below.any():
            return None, f"{head}: {name} has no signal at or below 2000 us to compare with"
        thrust = t.columns["thrust_n"]
        at_top = float(np.mean(thrust[s >= s.max() - 0.5]))
        s2000 = float(s[below].max())
        at_2000 = float(np.mean(thrust[below & (s >= s2000 - 0.5)]))
        if not at_top >= at_2000 + 0.02 * abs(at_2000):
            return None, (f"{head}: in {name} the thrust does not rise beyond 2000 us "
                          f"({at_2000:.4g} N at {s2000:g} us, {at_top:.4g} N at {s.max():g} "
                          "us): an ESC that saturates at 2000 us")
    return (1000.0, top), (
        f"PWM range 1000-{top:g} us inferred from the data (no --pwm-range): {n_beyond} rows "
        f"beyond 2000 us, every file that goes beyond ends at {top:g} us and its thrust still "
        "rises there; duty 0 taken at 1000 us, duty 1 at the highest signal (give "
        "--pwm-range to set another range, e.g. 1100,2400)")


def _lower_motor(table: BenchTable, duty: np.ndarray, notes: list[str]) -> None:
    """A coaxial unit's lower-motor voltage and current combined into the unit's; a note
    when one command drives both motors (every row on the duty diagonal).

    Voltage: the mean of the two motors' (they share a supply, or the model's one voltage
    input stands for both); current: ``(V_u I_u + V_l I_l) / V``, the current at the unit's
    voltage that draws both motors' power (the plain sum on one supply). The motors' own
    currents stay in the table as ``current_upper_a`` and ``current_lower_a``.
    """
    c, path = table.columns, table.path
    lower = [n for n in ("voltage_lower_v", "current_lower_a") if n in c]
    if not table.coaxial:
        if lower:
            raise InputError(f"{', '.join(table.headers.get(n, n) for n in lower)}: a lower "
                             "motor's voltage or current belongs to a coaxial unit; map its "
                             "ESC signal too (esc_lower=...)", file=path,
                             column=table.headers.get(lower[0]))
        return
    if np.all(duty[:, 0] == duty[:, 1]):
        same = table.headers.get("esc_us") == table.headers.get("esc_lower_us")
        src = (f"one ESC column ('{table.headers.get('esc_us')}') drives both motors"
               if same and "esc_us" in table.headers else "upper and lower duty are equal on "
               "every row")
        notes.append(f"{src}: the unit is measured only on its duty diagonal (upper = lower); "
                     "a duty split (the yaw of a differential duty) is outside the data")
    v_u = c["voltage_v"]
    v_l = c.get("voltage_lower_v", v_u)
    if "voltage_lower_v" in c:
        v = (v_u + v_l) / 2
        diff = np.abs(v_u - v_l) / np.maximum(v, 1e-9)
        worst = int(np.argmax(diff))
        notes.append(f"two supply voltages (upper '{table.headers['voltage_v']}', lower "
                     f"'{table.headers['voltage_lower_v']}'): the unit's voltage is their mean; "
                     f"they differ by up to {abs(v_u[worst] - v_l[worst]):.3g} V "
                     f"({100 * diff[worst]:.2g} %)")
        if diff[worst] > 0.05:
            notes.append(f"warning: the motors' supplies differ by more than 5 % (line "
                         f"{table.lines[worst]}): the unit model has one voltage input, the "
                         "mean")
        c["voltage_v"] = v
        del c["voltage_lower_v"]
    if "current_lower_a" in c:
        if "current_a" not in c:
            raise InputError("a lower motor's current without the upper's: map current= "
                             "too (or neither)", file=path,
                             column=table.headers.get("current_lower_a"))
        i_u, i_l = c["current_a"], c.pop("current_lower_a")
        c["current_upper_a"], c["current_lower_a"] = i_u, i_l
        c["current_a"] = (v_u * i_u + v_l * i_l) / c["voltage_v"]
        notes.append("the unit's current is both motors' current together: upper "
                     f"'{table.headers['current_a']}' + lower "
                     f"'{table.headers['current_lower_a']}'"
                     + (" (each weighted by its supply voltage over the unit's: the current "
                        "at the unit's voltage drawing the same power)"
                        if "voltage_lower_v" in table.headers else ""))
    elif "current_a" in c:
        notes.append(f"one current column ('{table.headers['current_a']}'): taken as the "
                     "unit's (both motors') supply current")


def _assumed_torque(table: BenchTable, cols, k: float, notes: list[str]) -> np.ndarray:
    """Reaction torque from ``torque_per_thrust`` `k` for a file without a torque column.

    Single unit: ``k * thrust``. Coaxial: the net torque (positive opposing the upper rotor)
    ``k * thrust * (I_u - I_l) / (I_u + I_l)``: the two rotors' torques together are `k`
    times the stack's thrust, and split between them as the motors' currents do (a motor's
    torque is its torque constant times its current, the same motor on both; the no-load
    current is neglected). That needs each motor's current.
    """
    c, path = table.columns, table.path
    if "torque_nm" in c:
        raise InputError(f"--torque-per-thrust is for files without a torque column; this "
                         f"file has '{table.headers.get('torque_nm')}': drop one", file=path,
                         parameter="torque_per_thrust")
    thrust = cols["thrust_n"]
    if not table.coaxial:
        notes.append(f"no torque column: reaction torque taken as {k:g} m x thrust "
                     "(--torque-per-thrust, assumed, not measured): the fitted torque is "
                     "this assumption")
        return k * thrust
    if "current_upper_a" not in c:
        raise InputError("a coaxial unit's net torque is the difference of its rotors' "
                         "torques: --torque-per-thrust on a coaxial recording needs each "
                         "motor's current to split it (map current= and current_lower=)",
                         file=path, parameter="torque_per_thrust")
    i_u, i_l = c["current_upper_a"], c["current_lower_a"]
    total = i_u + i_l
    share = np.where(total > 1e-9, (i_u - i_l) / np.where(total > 1e-9, total, 1.0), 0.0)
    notes.append(f"no torque column: net torque taken as {k:g} m x thrust x (I_upper - "
                 "I_lower) / (I_upper + I_lower) (--torque-per-thrust, assumed, not measured: "
                 "both rotors' torques together k times the stack's thrust, split as the "
                 "motors' currents; no-load current neglected)")
    return k * thrust * share


def _degenerate(table: BenchTable, duty: np.ndarray, notes: list[str]) -> None:
    """Refuse a file no model can be fitted to: no supply voltage, a thrust that never moves
    while the signal does.

    A constant torque or current column (a cell not connected) is dropped with a note.
    """
    c, path = table.columns, table.path
    col = lambda name: table.headers.get(name, name)  # noqa: E731
    volt = c["voltage_v"]
    if np.any(volt <= 0):
        i = int(np.argmax(volt <= 0))
        raise InputError(f"{volt[i]:g} V: the supply voltage must be positive (reversed "
                         "leads or the wrong column? the unit models are fitted against it)",
                         file=path, line=int(table.lines[i]), column=col("voltage_v"))
    thrust = c["thrust_n"]
    if np.ptp(thrust) == 0 and np.any(np.ptp(duty, axis=0) > 0):
        raise InputError(f"thrust is constant ({thrust[0]:g} N on all {len(thrust)} rows) while "
                         "the signal changes: the load cell did not respond, there is nothing "
                         "to fit",
                         file=path, line=int(table.lines[0]), column=col("thrust_n"))
    for name in ("torque_nm", "current_a"):
        if name in c and len(c[name]) > 1 and np.ptp(c[name]) == 0:
            notes.append(f"column '{col(name)}' is constant ({c[name][0]:g}): no sensor, "
                         f"{name} not fitted")
            del c[name]


# Factors between thrust units a column may switch between mid-file: kgf <-> N.
_UNIT_JUMPS = (9.80665,)


def _mixed_units(table: BenchTable, cols, keep: np.ndarray) -> None:
    """Refuse a thrust column that changes unit part-way (rows in kgf, then in N).

    Between consecutive rows whose duty differs by 0.1 or less, both above 2 % of the file's
    largest thrust, thrust changes by a factor of ~3 at most (it grows about as duty²) and
    smoothly: the change at one row matches the change at the rows either side. A unit switch
    multiplies that one row's change by 9.81 (or divides it) and keeps the next rows' change
    as before; a lone corrupt cell (up, then back down) does not look like that. A switch at
    the first or last usable row pair is not detected.
    """
    idx = np.flatnonzero(keep)
    if len(idx) < 3:
        return
    thrust = np.abs(cols["thrust_n"][idx])
    drive = cols["duty"][idx].max(axis=1)
    floor = 0.02 * float(thrust.max())
    a, b = thrust[:-1], thrust[1:]
    near = (np.abs(np.diff(drive)) <= 0.1 + 1e-9) & (a > floor) & (b > floor)
    lr = np.where(near, np.log(np.where(near, b, 1.0) / np.where(near, a, 1.0)), 0.0)
    for k in np.flatnonzero(near[1:-1]) + 1:
        # both neighbours usable and agreeing within a factor 3: a smooth run around k (an
        # ESC cut-out, thrust collapsing then dwindling, is not)
        if not (near[k - 1] and near[k + 1]) or abs(lr[k - 1] - lr[k + 1]) > np.log(3.0):
            continue
        dev = lr[k] - (lr[k - 1] + lr[k + 1]) / 2
        for f in _UNIT_JUMPS:
            if abs(abs(dev) - np.log(f)) < np.log(1.25):
                i, j = idx[k], idx[k + 1]
                lines, t = cols["lines"], cols["thrust_n"]
                raise InputError(
                    f"thrust jumps by a factor of {b[k] / a[k]:.3g} from line {lines[i]} "
                    f"({t[i]:.4g} N) to line {lines[j]} ({t[j]:.4g} N), about {f:.4g} times "
                    "the change of the rows around it: the column seems to change unit there "
                    "(kgf and N mixed); record one unit per column",
                    file=table.path, line=int(lines[j]), column=table.headers.get("thrust_n"))


def _thrust_rises(table: BenchTable, cols, keep: np.ndarray, notes: list[str]) -> None:
    """Refuse a run whose thrust falls as duty rises over most of the range.

    Uses the rank correlation of thrust with duty (coaxial: the sum of both duties), so a
    dip within the noise (the ESC dead zone) does not count; a weak correlation is noted.
    """
    idx = np.flatnonzero(keep)
    drive = cols["duty"][idx].sum(axis=1)
    thrust = cols["thrust_n"][idx]
    if len(np.unique(drive)) < 3 or np.ptp(thrust) == 0:
        return
    rho = float(np.corrcoef(_ranks(drive), _ranks(thrust))[0, 1])
    col = table.headers.get("thrust_n", "thrust_n")
    if rho < 0:
        raise InputError(f"thrust falls as duty rises over most of the range (rank correlation "
                         f"{rho:.2f}): swapped columns, a reversed ESC signal or a broken "
                         "load cell; a unit model needs thrust rising with duty",
                         file=table.path, column=col)
    if rho < 0.5:
        notes.append(f"warning: thrust rises only weakly with duty (rank correlation "
                     f"{rho:.2f}): check the load cell")


def _ranks(x: np.ndarray) -> np.ndarray:
    """1-based ranks, ties given their average rank."""
    _, inv, counts = np.unique(x, return_inverse=True, return_counts=True)
    return (np.cumsum(counts) - (counts - 1) / 2)[inv]


def _duty(table: BenchTable, esc: str, duty: str, pwm_us, why_not: str = "") -> np.ndarray:
    lo, hi = pwm_us
    if duty in table.columns:
        d = table.columns[duty]
        bad = (d < -1e-9) | (d > 1 + 1e-9)
        what = "duty outside [0, 1]"
        values = d
    else:
        us = table.columns[esc]
        bad = (us < lo - 0.5) | (us > hi + 0.5)
        what = (f"ESC signal outside the PWM range {lo:g}-{hi:g} us "
                "(set the range with --pwm-range)" + (f"; {why_not}" if why_not else ""))
        values = us
        d = (us - lo) / (hi - lo)
    if bad.any():
        i = int(np.argmax(bad))
        name = duty if duty in table.columns else esc
        raise InputError(f"{values[i]:g}: {what}", file=table.path, line=int(table.lines[i]),
                         column=table.headers.get(name, name))
    return np.clip(d, 0.0, 1.0)


def _steps(duty: np.ndarray) -> np.ndarray:
    """Step index of each row: a new step wherever any duty changes."""
    change = np.any(np.diff(duty, axis=0) != 0, axis=1)
    return np.concatenate([[0], np.cumsum(change)])


def _settled(cols, settle_s: float, notes: list[str]) -> np.ndarray:
    step = _steps(cols["duty"])
    counts = np.bincount(step)
    keep = np.ones(len(step), dtype=bool)
    if counts.max() < 3 or settle_s <= 0:
        return keep
    t = cols["time_s"]
    start = t[np.searchsorted(step, step)]  # time of each step's first row
    transient = (t - start < settle_s) & (counts[step] >= 3)
    # keep at least the last sample of every step
    last = np.r_[step[1:] != step[:-1], True]
    keep = ~transient | last
    if (~keep).any():
        notes.append(f"{int((~keep).sum())} samples within {settle_s:g} s of a step change "
                     "(transient) dropped")
    return keep


def _tare(cols, notes: list[str]) -> np.ndarray:
    """Remove a load-cell offset seen at zero signal; drop those rows when there is one."""
    off = np.all(cols["duty"] <= 1e-9, axis=1)
    keep = np.ones(len(off), dtype=bool)
    if not off.any():
        return keep
    for name, unit in (("thrust_n", "N"), ("torque_nm", "N·m")):
        y = cols[name]
        if y is None:
            continue
        offset = float(np.mean(y[off]))
        spread = 3 * float(np.std(y[off])) / np.sqrt(off.sum()) if off.sum() > 1 else 0.0
        if abs(offset) > max(spread, 0.03 * float(np.max(np.abs(y)))):
            cols[name] = y - offset
            keep &= ~off
            notes.append(f"tare offset {offset:+.4g} {unit} at zero signal removed from "
                         f"{name}; {int(off.sum())} zero-signal rows dropped")
    return keep


def _saturated(cols, name: str, notes: list[str]) -> np.ndarray:
    """Drop repeats of one exact reading over three or more rows while the signal changes."""
    y = cols[name]
    keep = np.ones(len(cols["thrust_n"]), dtype=bool)
    if y is None or len(y) < 3:
        return keep
    # A load cell saturates at the top of its range; equal readings below it are a dead zone
    # (exact zeros) or a coarse resolution, both valid measurements.
    top = float(np.max(np.abs(y)))
    same = np.r_[False, y[1:] == y[:-1]]
    moved = np.r_[False, np.any(np.diff(cols["duty"], axis=0) != 0, axis=1)]
    i = 0
    while i < len(y):
        j = i
        while j + 1 < len(y) and same[j + 1]:
            j += 1
        if j - i >= 2 and moved[i + 1:j + 1].any() and top > 0 and abs(y[i]) >= top:
            keep[i + 1:j + 1] = False
            lines = cols["lines"]
            notes.append(f"{name} repeats {y[i]:.6g} from line {lines[i]} to {lines[j]} while "
                         f"the signal changes (saturated sensor): {j - i} rows dropped")
        i = j + 1
    return keep


def _broke_off(cols, keep: np.ndarray, notes: list[str]) -> np.ndarray:
    """Find where a run breaks off; drop it from there on, or up to where it restarts.

    An ESC cut-out: thrust (and current) collapse below half their peak while the signal
    stays at or above the signal of that peak. A supply current limit: thrust falls while the
    signal rises and the voltage sags more than 5 % below the run's median. After a break the
    run *restarts* at the first later row where the signal falls back into the lowest quarter
    of the file's signal range and the sweep from there gives, at the signals the part before
    the break covered, at least half its thrust (median over those rows whose earlier thrust
    was 10 % of its peak or more, two rows at least); the rows between are dropped, those from
    the restart on are kept and checked in turn. Otherwise everything after the break goes.
    """
    idx = np.flatnonzero(keep)
    out = np.ones(len(cols["thrust_n"]), dtype=bool)
    v_med = float(np.median(cols["voltage_v"][idx])) if len(idx) else 0.0
    drive = cols["duty"].max(axis=1)
    span = (float(drive[idx].min()), float(drive[idx].max())) if len(idx) else (0.0, 0.0)
    lines = cols["lines"]
    while len(idx):
        found = _first_break(cols, idx, v_med)
        if found is None:
            break
        k, note = found
        r = _restart(cols, drive, idx, k, span)
        if r is None:
            out[idx[k:]] = False
            notes.append(f"{note}; {len(idx) - k} rows dropped")
            break
        out[idx[k:r]] = False
        notes.append(f"{note}; {r - k} rows dropped (lines {lines[idx[k]]} to "
                     f"{lines[idx[r - 1]]}); the run restarted at line {lines[idx[r]]} (signal "
                     f"back to duty {drive[idx[r]]:.3g}, thrust as before the break): its "
                     f"{len(idx) - r} rows from there are kept")
        idx = idx[r:]
    return out


def _first_break(cols, idx: np.ndarray, v_med: float) -> tuple[int, str] | None:
    """(position in `idx` of the first row of a break, what happened), or None."""
    duty, thrust, volt = cols["duty"], cols["thrust_n"], cols["voltage_v"]
    current, lines = cols["current_a"], cols["lines"]
    peak = None
    for k, i in enumerate(idx):
        if peak is None or thrust[i] > thrust[peak]:
            peak = i
        drive_held = np.all(duty[i] >= duty[peak] - 1e-9) and np.max(duty[peak]) > 0.2
        cut_current = current is None or current[i] < 0.5 * current[peak]
        if drive_held and i != peak and thrust[i] < 0.5 * thrust[peak] and cut_current:
            return k, (f"ESC cut-out at line {lines[i]}: thrust fell from {thrust[peak]:.4g} "
                       f"to {thrust[i]:.4g} N while the signal stayed high")
        if k == 0:
            continue
        p = idx[k - 1]
        rising = np.all(duty[i] >= duty[p]) and np.any(duty[i] > duty[p])
        if rising and thrust[i] < thrust[p] and volt[i] < 0.95 * v_med:
            return k, (f"run broke off at line {lines[i]}: thrust fell from {thrust[p]:.4g} "
                       f"to {thrust[i]:.4g} N while the signal rose, supply sagged to "
                       f"{volt[i]:.3g} V from {v_med:.3g} V (supply current limit)")
    return None


def _restart(cols, drive: np.ndarray, idx: np.ndarray, k: int,
             span: tuple[float, float]) -> int | None:
    """Position in `idx` where the run restarts after the break at `k` (`_broke_off`)."""
    lo, hi = span
    low = lo + 0.25 * (hi - lo)
    thrust = cols["thrust_n"]
    before = idx[:k]
    if len(before) < 2:
        return None
    order = np.argsort(drive[before], kind="stable")
    ref_d, ref_t = drive[before][order], thrust[before][order]
    peak = float(ref_t.max())
    for r in range(k + 1, len(idx)):
        i, p = idx[r], idx[r - 1]
        if not (drive[i] < drive[p] and drive[i] <= low + 1e-9):
            continue
        after = idx[r:]
        inside = (drive[after] >= ref_d[0]) & (drive[after] <= ref_d[-1])
        ref = np.interp(drive[after][inside], ref_d, ref_t)
        loaded = ref >= 0.1 * peak
        if loaded.sum() >= 2 and np.median(thrust[after][inside][loaded]
                                           / ref[loaded]) >= 0.5:
            return r
    return None


def _coaxial_torque_sign(data: BenchData) -> BenchData:
    """Net coaxial torque is taken positive when it opposes the upper rotor."""
    if data.torque_nm is None:  # the caller checks: a recording with a torque column
        raise AssertionError("coaxial torque sign without torque data")
    du, dl = data.duty[:, 0], data.duty[:, 1]
    upper_led = du > dl + 0.15
    lower_led = dl > du + 0.15
    notes = list(data.assumptions)
    if upper_led.any() and lower_led.any():
        if np.mean(data.torque_nm[upper_led]) < np.mean(data.torque_nm[lower_led]):
            notes.append("net torque larger when the lower rotor leads: sign flipped so it "
                         "is positive opposing the upper rotor")
            return replace(data, torque_nm=-data.torque_nm, assumptions=tuple(notes))
        notes.append("net torque positive opposing the upper rotor (checked on differential "
                     "duties)")
    else:
        notes.append("no differential duties: net torque sign taken as recorded (positive "
                     "opposing the upper rotor)")
    return replace(data, assumptions=tuple(notes))


def iter_levels(data: BenchData) -> Iterable[tuple[float, np.ndarray]]:
    """(voltage, row mask) of every voltage level, for leave-one-level-out checks."""
    level, level_v = data.voltage_levels()
    for k, v in enumerate(level_v):
        yield float(v), level == k
