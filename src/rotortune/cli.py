"""The ``rotortune`` command line: a thin shell over the library.

Every command prints one JSON object on stdout with ``--json``, progress and tables
otherwise; exit code 0 on success, 1 for a problem with the user's input (one message, no
traceback), 2 for bad usage.
"""
from __future__ import annotations

import json
import sys
from enum import Enum
from pathlib import Path
from typing import Any, Callable, List, Optional

import typer
from rich.console import Console
from rich.markup import escape
from rich.table import Table

from rotortune.core.errors import InputError

app = typer.Typer(add_completion=False, no_args_is_help=True, pretty_exceptions_enable=False,
                  help="Pre-flight PID tuning for multirotors with single and coaxial units.")
bench_app = typer.Typer(no_args_is_help=True, help="Thrust-bench data: fit unit models, "
                        "estimate sensor noise and motor lag.")
vehicle_app = typer.Typer(no_args_is_help=True, help="Vehicle files: validate and inspect.")
log_app = typer.Typer(no_args_is_help=True, help="Stand and flight logs: PX4 ULog, ArduPilot "
                      "DataFlash, CSV.")
app.add_typer(bench_app, name="bench")
app.add_typer(vehicle_app, name="vehicle")
app.add_typer(log_app, name="log")

# Tables stay readable when piped to a file (rich would otherwise assume 80 columns).
out = Console(width=None if sys.stdout.isatty() else 160)
err = Console(stderr=True)


class Kind(str, Enum):
    single = "single"
    coaxial = "coaxial"


class Family(str, Enum):
    auto = "auto"
    polynomial = "polynomial"
    takagi_sugeno = "takagi-sugeno"


def _run(fn: Callable[[], Any]) -> None:
    """Run a command body; input problems become one message and exit code 1."""
    try:
        fn()
    except InputError as exc:
        err.print(f"[bold red]error:[/] {escape(str(exc))}", highlight=False, soft_wrap=True)
        raise typer.Exit(1)
    except KeyboardInterrupt:
        err.print("interrupted: no output was left half-written")
        raise typer.Exit(130)


def _emit_json(obj: dict) -> None:
    sys.stdout.write(json.dumps(obj, indent=1, allow_nan=False) + "\n")


def _print_notes(notes) -> None:
    """The notes and assumptions of a result, one a line."""
    for n in notes:
        out.print(f"  - {escape(n)}", highlight=False, soft_wrap=True)


def _numbers(text: str, n: int, field: str, kind=float) -> tuple:
    try:
        values = tuple(kind(v) for v in text.split(","))
    except ValueError:
        raise InputError(f"'{text}' is not {n} comma-separated numbers", field=field) from None
    if len(values) != n:
        raise InputError(f"expected {n} comma-separated values, got {len(values)}",
                         field=field)
    return values


def _columns(text: Optional[str]):
    from rotortune.bench.table import ColumnMap

    return None if text is None else ColumnMap.parse(text)


# ---------------------------------------------------------------------------- bench fit
@bench_app.command("fit")
def bench_fit(
    files: List[Path] = typer.Argument(..., help="Bench CSV files of one unit (one per battery "
                                       "voltage or run)."),
    kind: Optional[Kind] = typer.Option(None, help="single or coaxial; detected if omitted."),
    orders: Optional[str] = typer.Option(None, help="Polynomial orders, e.g. 3,1 (single) or "
                                         "3,3,1 (coaxial)."),
    family: Family = typer.Option(Family.auto, help="Model family; auto picks by held-out "
                                  "error for coaxial units."),
    rules: int = typer.Option(6, min=2, max=16, help="Fuzzy rules of the Takagi-Sugeno model."),
    columns: Optional[str] = typer.Option(None, help="Column mapping for non-Tyto tables: "
                                          "'esc=PWM:us,thrust=F:kgf,voltage=V:V' or a YAML "
                                          "file."),
    pwm_range: str = typer.Option("1000,2000", help="ESC signal of duty 0 and 1, us."),
    out_path: Optional[Path] = typer.Option(None, "--out", help="Model file to write "
                                            "[default: <first file>.model.json here]."),
    report: Optional[Path] = typer.Option(None, help="Also draw the residual figure (PNG)."),
    seed: int = typer.Option(0, help="Seed of the Takagi-Sugeno start and CV folds."),
    as_json: bool = typer.Option(False, "--json", help="Print one JSON summary on stdout."),
) -> None:
    """Fit a unit model (thrust, torque, current vs duty and voltage) to bench files.

    Examples:

      rotortune bench fit bench/front_22v.csv bench/front_25v.csv --out models/front.json

      rotortune bench fit coax_*.csv --kind coaxial --report coax-fit.png --json
    """
    def body():
        from rotortune.bench.data import load_bench
        from rotortune.propulsion.fit import fit_unit
        from rotortune.propulsion.model_file import save_model

        pwm = _numbers(pwm_range, 2, "--pwm-range")
        order_t = _numbers(orders, len(orders.split(",")), "--orders", int) if orders else None
        with err.status("reading bench files"):
            data = load_bench(files, kind=kind.value if kind else None, pwm_us=pwm,
                              columns=_columns(columns))
        with err.status(f"fitting {data.kind} unit ({len(data)} points)"):
            model = fit_unit(data, family=family.value, orders=order_t, rules=rules, seed=seed)
        target = out_path or Path(f"{files[0].stem}.model.json")
        save_model(model, target)
        if report is not None:
            from rotortune.propulsion.figure import residual_figure

            residual_figure(model, data, report)
        summary = fit_summary(model, target, report)
        if as_json:
            _emit_json(summary)
        else:
            _print_fit(summary)

    _run(body)


def fit_summary(model, path: Path, figure: Optional[Path] = None) -> dict:
    """The ``bench fit --json`` object of a fitted model."""
    r = model.report
    keys = {"thrust": "n", "torque": "nm", "current": "a"}
    summary = {"kind": r["kind"], "family": r["family"], "rows": r["rows"],
               "voltages_v": r["voltages_v"]}
    for name, sfx in keys.items():
        e = r.get(name)
        summary[name] = None if e is None else {
            f"rmse_{sfx}": e[f"rmse_{sfx}"], "r2": e["r2"], f"max_err_{sfx}": e[f"max_err_{sfx}"],
            f"lovo_rmse_{sfx}": e[f"lovo_rmse_{sfx}"]}
    summary.update({"validation": r["validation"], "monotone": r["monotone"],
                    "validity": r["validity"], "candidates": r.get("candidates"),
                    "assumptions": r["assumptions"], "model": str(path),
                    "figure": None if figure is None else str(figure)})
    return summary


def _print_fit(s: dict) -> None:
    t = Table(title=f"{s['kind']} unit, {s['family']} model: {s['rows']} points at "
              f"{', '.join(f'{v:g}' for v in s['voltages_v'])} V")
    for col in ("output", "RMSE", "R²", "max error", "leave-one-voltage-out RMSE"):
        t.add_column(col, justify="right" if col != "output" else "left")
    for name, unit in (("thrust", "n"), ("torque", "nm"), ("current", "a")):
        e = s[name]
        if e is None:
            continue
        u = {"n": "N", "nm": "N·m", "a": "A"}[unit]
        lovo = e[f"lovo_rmse_{unit}"]
        t.add_row(name, f"{e[f'rmse_{unit}']:.4g} {u}", f"{e['r2']:.5f}",
                  f"{e[f'max_err_{unit}']:.4g} {u}", "-" if lovo is None else f"{lovo:.4g} {u}")
    out.print(t)
    v = s["validity"]
    out.print("validity box: " + ", ".join(f"{n} {lo:.3g}..{hi:.3g}" for n, lo, hi in
                                           zip(v["inputs"], v["lower"], v["upper"])))
    if s.get("candidates"):
        out.print("candidates: " + ", ".join(
            f"{c['family']} {c['heldout_rmse_n']:.4g} N" + (" (chosen)" if c["chosen"] else "")
            for c in s["candidates"]))
    out.print("[bold]assumptions and notes[/]:")
    _print_notes(s["assumptions"])
    out.print(f"model written to {s['model']}" + (f", figure to {s['figure']}"
                                                   if s["figure"] else ""))


# -------------------------------------------------------------------------- bench noise
@bench_app.command("noise")
def bench_noise(
    file: Path = typer.Argument(..., help="Bench or stand log with IMU columns."),
    columns: Optional[str] = typer.Option(None, help="Column mapping for non-Tyto tables."),
    out_path: Optional[Path] = typer.Option(None, "--out", help="Write the noise as YAML "
                                            "(with --vehicle: the updated vehicle file)."),
    vehicle: Optional[str] = typer.Option(None, help="Vehicle file (or bundled name) to copy "
                                          "to --out with its sensors.noise replaced."),
    as_json: bool = typer.Option(False, "--json", help="Print one JSON summary on stdout."),
) -> None:
    """Estimate measurement-noise standard deviations from IMU columns, per throttle level.

    Examples:

      rotortune bench noise bench/vibration.csv --out noise.yaml

      rotortune bench noise bench/vibration.csv --vehicle vehicle.yaml --out vehicle-noise.yaml
    """
    def body():
        from rotortune.bench.noise import estimate_noise, write_noise_yaml
        from rotortune.bench.table import read_bench_file
        from rotortune.airframe.vehicle import write_vehicle_with_noise

        if vehicle is not None and out_path is None:
            raise InputError("--vehicle needs --out: the vehicle file is never overwritten",
                             field="--out")
        est = estimate_noise(read_bench_file(file, _columns(columns), require=()))
        if vehicle is not None:
            write_vehicle_with_noise(vehicle, out_path, est.sensor_noise())
        elif out_path is not None:
            write_noise_yaml(est, out_path)
        summary = {"file": str(file), "sensors": {"noise": est.sensor_noise()},
                   "std": est.std, "by_throttle": [
                       {"signal": lv.signal, "samples": lv.samples, "std": lv.std}
                       for lv in est.by_throttle],
                   "notes": list(est.notes), "out": None if out_path is None else str(out_path)}
        if as_json:
            _emit_json(summary)
            return
        t = Table(title=f"noise in {file.name}")
        t.add_column("channel")
        t.add_column("std (SI)", justify="right")
        for k, v in est.std.items():
            t.add_row(k, f"{v:.4g}")
        out.print(t)
        out.print("vehicle file sensors.noise: " + ", ".join(
            f"{k}: {v:.3g}" for k, v in est.sensor_noise().items()))
        _print_notes(est.notes)

    _run(body)


# ---------------------------------------------------------------------------- bench lag
@bench_app.command("lag")
def bench_lag(
    file: Path = typer.Argument(..., help="ESC step test sampled at 20 Hz or more."),
    columns: Optional[str] = typer.Option(None, help="Column mapping for non-Tyto tables."),
    signal: str = typer.Option("auto", help="Response column: auto, rpm, rpm_optical or "
                               "thrust_n."),
    as_json: bool = typer.Option(False, "--json", help="Print one JSON summary on stdout."),
) -> None:
    """Fit first-order motor/ESC rise and fall time constants to a step test.

    Example:

      rotortune bench lag bench/steps.csv --json
    """
    def body():
        from rotortune.bench.lag import fit_motor_lag
        from rotortune.bench.table import read_bench_file

        lag = fit_motor_lag(read_bench_file(file, _columns(columns), require=("time",)),
                            signal=signal)
        summary = {"file": str(file), "rise_s": lag.rise_s, "fall_s": lag.fall_s,
                   "dead_s": lag.dead_s, "response": lag.response,
                   "sample_rate_hz": lag.sample_rate_hz, "steps": len(lag.steps),
                   "notes": list(lag.notes)}
        if as_json:
            _emit_json(summary)
            return
        fmt = lambda v: "-" if v is None else f"{v * 1000:.1f} ms"  # noqa: E731
        out.print(f"motor lag from {len(lag.steps)} steps of {lag.response} at "
                  f"{lag.sample_rate_hz:.0f} Hz: rise {fmt(lag.rise_s)}, fall {fmt(lag.fall_s)}"
                  f", dead time {fmt(lag.dead_s)}")
        _print_notes(lag.notes)

    _run(body)


# ------------------------------------------------------------------------- vehicle show
@vehicle_app.command("show")
def vehicle_show(
    file: str = typer.Argument(..., help="vehicle.yaml, or a bundled name: kruk, falcon-v5."),
    as_json: bool = typer.Option(False, "--json", help="Print one JSON summary on stdout."),
) -> None:
    """Validate a vehicle file and show thrust, hover duties, allocation and authority.

    Examples:

      rotortune vehicle show kruk

      rotortune vehicle show my-uav/vehicle.yaml --json
    """
    def body():
        from rotortune.airframe.effectiveness import summarize
        from rotortune.airframe.vehicle import load_vehicle

        summary = summarize(load_vehicle(file))
        if as_json:
            _emit_json(summary.to_dict())
        else:
            print_vehicle(summary)

    _run(body)


def print_vehicle(summary) -> None:
    """Rich tables of a `VehicleSummary`."""
    d = summary.to_dict()
    full, empty = d["battery_full"], d["battery_empty"]
    out.print(f"[bold]{d['name']}[/]  {d['mass_kg']:g} kg, {d['motors']} motors in "
              f"{len(d['units'])} units  ({d['file']})", highlight=False)
    t = Table(title="at full / empty battery")
    t.add_column("")
    t.add_column(f"{full['voltage_v']:g} V", justify="right")
    t.add_column(f"{empty['voltage_v']:g} V", justify="right")
    t.add_row("max thrust", f"{full['max_thrust_n']:.1f} N ({full['max_thrust_kgf']:.2f} kgf)",
              f"{empty['max_thrust_n']:.1f} N ({empty['max_thrust_kgf']:.2f} kgf)")
    t.add_row("thrust / weight", f"{full['thrust_to_weight']:.2f}",
              f"{empty['thrust_to_weight']:.2f}")
    for axis in ("roll", "pitch", "yaw"):
        a, b = full["authority_nm"][axis], empty["authority_nm"][axis]
        f = lambda x: "n/a" if x["negative"] is None else (  # noqa: E731
            f"{x['negative']:+.2f} / {x['positive']:+.2f} N·m")
        t.add_row(f"{axis} authority at hover", f(a), f(b))
    out.print(t)
    u = Table(title="units at hover (full / empty battery)")
    for col in ("unit", "kind", "motors", "spin", "arm from CoM (m)", "hover thrust (N)",
                "max thrust (N)", "hover duty full", "hover duty empty"):
        u.add_column(col, no_wrap=True)
    for spec, a, b in zip(d["units"], full["units"], empty["units"]):
        duty = lambda x: "/".join(f"{v:.3f}" for v in x["hover_duty"]) + (  # noqa: E731
            " (extrapolated)" if x["extrapolated"] else "")
        u.add_row(spec["name"], spec["kind"], ",".join(map(str, spec["motors"])),
                  ",".join(spec["spin"]), ",".join(f"{v:+.3f}" for v in spec["arm_m"]),
                  f"{a['hover_thrust_n']:.2f}", f"{a['max_thrust_n']:.2f}", duty(a), duty(b))
    out.print(u)
    e = Table(title="effectiveness matrix at full battery: wrench per unit thrust (T, N) "
              "and per coaxial net torque (Q, N·m)")
    e.add_column("row", no_wrap=True)
    for c in full["effectiveness"]["columns"]:
        name, _, what = c.partition(".")
        e.add_column(f"{name} {'T' if what == 'thrust_n' else 'Q'}", justify="right")
    for name, row in zip(full["effectiveness"]["rows"], full["effectiveness"]["matrix"]):
        e.add_row(name, *(f"{v:+.3f}" for v in row))
    out.print(e)
    for w in d["warnings"]:
        out.print(f"[yellow]warning:[/] {escape(w)}", highlight=False, soft_wrap=True)


# ----------------------------------------------------------------------------- log info
@log_app.command("info")
def log_info(
    file: Path = typer.Argument(..., help="A PX4 .ulg, an ArduPilot .bin or a CSV log."),
    columns: Optional[str] = typer.Option(None, help="Column mapping of a CSV log, e.g. "
                                          "'time=Time (ms):ms,pitch_sp=Consigne Angle (°):deg,"
                                          "pitch=Position Angulaire X (°):deg'."),
    as_json: bool = typer.Option(False, "--json", help="Print one JSON summary on stdout."),
) -> None:
    """Show a log's format, duration, streams and rates, axes and the gains it carries.

    Examples:

      rotortune log info flight.ulg

      rotortune log info stand.csv --columns "time=t:ms,pitch_sp=sp:deg,pitch=angle:deg" --json
    """
    def body():
        from rotortune.logs import read_log

        log = read_log(file, columns)
        d = log.to_dict()
        if as_json:
            _emit_json(d)
            return
        out.print(f"[bold]{file}[/]: {d['format']}, {d['duration_s']:.1f} s, "
                  f"{len(log.parameters)} parameters", highlight=False)
        t = Table(title="streams")
        for col in ("stream", "samples", "rate (median) Hz", "gaps"):
            t.add_column(col)
        for name, st in log.streams.items():
            t.add_row(name, str(st.n), f"{st.rate_hz:.1f}", str(len(st.gaps)))
        out.print(t)
        out.print("axes with setpoint and measurement: " + (", ".join(log.axes()) or "none"))
        gains = log.gains()
        if gains:
            out.print("gains: " + ", ".join(f"{k}={v:g}" for k, v in sorted(gains.items())),
                      highlight=False)
        _print_notes(log.notes)

    _run(body)


# ---------------------------------------------------------------------------------- sim
class Plant(str, Enum):
    axis = "axis"
    stand = "stand"
    full = "full"


@app.command("sim")
def sim(
    vehicle: str = typer.Argument(..., help="vehicle.yaml, or a bundled name: kruk, falcon-v5."),
    scenario: str = typer.Option(..., help="Builtin scenario (roll-step, pitch-doublet, "
                                 "yaw-step, climb-step, full-manoeuvre) or a scenario file."),
    gains: Optional[Path] = typer.Option(None, help="Gains file (a 'controller:' section), "
                                         "or the gains a vehicle flew: a PX4/ArduPilot "
                                         ".params/.param file or a .ulg/.bin log; default "
                                         "the vehicle file's."),
    plant: Optional[Plant] = typer.Option(None, help="Plant; default the scenario's, else axis."),
    axis: Optional[str] = typer.Option(None, help="Axis of the axis plant: roll, pitch, yaw, "
                                       "vertical; default the scenario's."),
    seed: int = typer.Option(0, help="Noise seed."),
    noise: bool = typer.Option(True, help="Add the vehicle's sensor noise."),
    substeps: int = typer.Option(4, min=1, max=64, help="Physics sub-steps per control step."),
    motor_lag: Optional[str] = typer.Option(None, help="Motor lag 'RISE,FALL' in seconds."),
    voltage: str = typer.Option("constant", help="Battery: constant, sag or linear."),
    out_dir: Path = typer.Option(Path("runs/sim"), "--out", help="Folder for trajectory.csv "
                                 "and trajectory.png."),
    as_json: bool = typer.Option(False, "--json", help="Print one JSON summary on stdout."),
) -> None:
    """Simulate a vehicle with its gains on a scenario; write the trajectory and a figure.

    Examples:

      rotortune sim kruk --scenario roll-step

      rotortune sim vehicle.yaml --scenario my-test.yaml --gains gains.yaml --plant full --json
    """
    def body():
        from rotortune.dynamics.compile import SimOptions
        from rotortune.core.runs import Run, vehicle_inputs
        from rotortune.sim.run import simulate
        from rotortune.airframe.vehicle import load_vehicle

        if voltage not in ("constant", "sag", "linear"):
            raise InputError("expected constant, sag or linear", field="--voltage")
        lag = _numbers(motor_lag, 2, "--motor-lag") if motor_lag else None
        opts = SimOptions(substeps=substeps, motor_lag_s=lag, voltage=voltage, noise=noise)
        v = load_vehicle(vehicle)
        inputs = vehicle_inputs(v) + [p for p in (Path(scenario), gains)
                                      if p is not None and p.is_file()]
        run = Run(out_dir, "sim", {"vehicle": vehicle, "scenario": scenario, "gains": gains,
                                   "plant": plant, "axis": axis, "seed": seed, "noise": noise,
                                   "substeps": substeps, "motor_lag": motor_lag,
                                   "voltage": voltage}, inputs)
        with err.status("simulating"):
            tr = simulate(v, scenario, gains, plant=plant.value if plant else None,
                          axis=axis, seed=seed, options=opts)
        with run:
            csv_path = tr.to_csv(out_dir / "trajectory.csv")
            fig_path = out_dir / "trajectory.png"
            tr.plot(fig_path)
            run.step("simulate", outputs=[csv_path, fig_path])
        summary = {"vehicle": tr.vehicle, "scenario": tr.scenario, "plant": tr.plant,
                   "seed": seed, "stable": tr.stable, "steps": tr.steps,
                   "duration_s": float(tr.time[-1]) if tr.steps else 0.0,
                   "ise": {a: tr.ise(a) for a in tr.axes()},
                   "saturated_steps": int(tr.saturated.sum()), "notes": list(tr.notes),
                   "files": {"trajectory": str(csv_path), "figure": str(fig_path)}}
        run.finish({k: summary[k] for k in ("stable", "steps", "ise", "saturated_steps")})
        if as_json:
            _emit_json(summary)
            return
        state = "[green]stable[/]" if tr.stable else "[bold red]UNSTABLE: diverged, stopped early[/]"
        out.print(f"{tr.vehicle}, {tr.scenario} on the {tr.plant} plant: {state}, "
                  f"{tr.steps} steps, {summary['saturated_steps']} saturated")
        for a, v in summary["ise"].items():
            unit = "m²·s" if a == "vertical" else "rad²·s"
            out.print(f"  ISE {a}: {v:.5g} {unit}")
        _print_notes(tr.notes)
        out.print(f"trajectory: {csv_path}, figure: {fig_path}")

    _run(body)


# --------------------------------------------------------------------------------- tune
class StageChoice(str, Enum):
    axis = "axis"
    stand = "stand"
    full = "full"
    all = "all"


@app.command("tune")
def tune_cmd(
    vehicle: str = typer.Argument(..., help="vehicle.yaml, or a bundled name: kruk, falcon-v5."),
    stage: StageChoice = typer.Option(StageChoice.all, help="axis, stand, full or all."),
    axis: Optional[List[str]] = typer.Option(None, help="Loops of the axis stage (repeat): "
                                             "roll, pitch, yaw, vertical; default all."),
    budget: int = typer.Option(8, min=0, max=200, help="Generations of the global search per "
                               "stage; 0 scores the starting gains only (manual tuning)."),
    seed: int = typer.Option(0, help="Seed of the search and of the noise."),
    robust: str = typer.Option("cautious", help="cautious (worst case over the robust set) "
                               "or nominal."),
    quantile: float = typer.Option(1.0, min=0.5, max=1.0, help="Score candidates by this "
                                   "quantile of their costs over the robust set (1: worst)."),
    gains: Optional[Path] = typer.Option(None, help="Start from these gains (a 'controller:' "
                                         "file) instead of the vehicle file's."),
    set_: Optional[List[str]] = typer.Option(None, "--set", help="Override a starting gain, "
                                             "e.g. --set roll.rate.p=0.12, or a firmware "
                                             "parameter, --set MC_ROLLRATE_P=0.12 (repeat)."),
    structure: Optional[str] = typer.Option(None, help="Controller structure to tune in: "
                                            "cascade, px4 or ardupilot [default: the vehicle "
                                            "file's]; px4/ardupilot give firmware parameters "
                                            "for rotortune export."),
    out_path: Path = typer.Option(Path("gains.yaml"), "--out", help="Gains file to write."),
    report: Optional[Path] = typer.Option(None, help="Folder for the tuning report "
                                          "[default: <out>-report/]."),
    as_json: bool = typer.Option(False, "--json", help="Print one JSON summary on stdout."),
) -> None:
    """Tune the gains: per axis (rate, then angle loop), on the stand, then merged.

    Examples:

      rotortune tune kruk --out kruk-gains.yaml

      rotortune tune vehicle.yaml --stage axis --axis roll --budget 20 --json

      rotortune tune kruk --set roll.rate.p=3.5 --budget 0      # score hand-set gains

      rotortune tune kruk --structure px4 --out px4-gains.yaml  # then: rotortune export
    """
    def body():
        from rich.progress import Progress

        from rotortune.control.gains import load_gains
        from rotortune.tuning.output import apply_overrides, summary, write_gains, write_report
        from rotortune.airframe.vehicle import Controller
        from rotortune.core.runs import Run, vehicle_inputs
        from rotortune.tuning.procedure import tune
        from rotortune.airframe.vehicle import load_vehicle

        if robust not in ("cautious", "nominal"):
            raise InputError("expected cautious or nominal", field="--robust")
        loops = tuple(axis) if axis else ("roll", "pitch", "yaw", "vertical")
        for lp in loops:
            if lp not in ("roll", "pitch", "yaw", "vertical"):
                raise InputError(f"unknown loop '{lp}' (roll, pitch, yaw, vertical)",
                                 field="--axis")
        if structure not in (None, "cascade", "px4", "ardupilot"):
            raise InputError("expected cascade, px4 or ardupilot", field="--structure")
        v = load_vehicle(vehicle)
        start = None
        if gains is not None or set_:
            ctl = load_gains(gains) if gains is not None else v.spec.controller
            if ctl is None or (structure and ctl.structure != structure):
                ctl = Controller(structure=structure or "cascade",
                                 params={} if structure not in (None, "cascade") else None)
            start = apply_overrides(ctl, set_ or [])
        with Progress(console=err, transient=True) as bar:
            task = bar.add_task("tuning", total=None)

            def progress(name, k, cost):
                bar.update(task, description=f"{name}: generation {k}, best cost {cost:.4g}")

            result = tune(v, stages=stage.value, loops=loops, budget=budget, seed=seed,
                          robust=robust, start=start, quantile=quantile, structure=structure,
                          progress=progress)
        folder = report or out_path.with_name(out_path.stem + "-report")
        run = Run(folder, "tune", {"vehicle": vehicle, "stage": stage, "axis": list(loops),
                                   "budget": budget, "seed": seed, "robust": robust,
                                   "quantile": quantile, "gains": gains, "set": set_ or [],
                                   "out": out_path},
                  vehicle_inputs(v) + ([gains] if gains is not None else []))
        with run:
            run.step("gains", outputs=[write_gains(result, v, out_path, seed=seed,
                                                   budget=budget, robust=robust)])
            with err.status("writing the tuning report"):
                run.step("report", outputs=write_report(result, v, folder))
        s = summary(result)
        s.update({"out": str(out_path), "report": str(folder)})
        run.finish({"stages": {st["name"]: {"cost": st["cost"], "ise": st["ise"],
                                            "stable_everywhere": st["stable_everywhere"]}
                               for st in s["stages"]}, "wall_s": s["wall_s"]})
        if as_json:
            _emit_json(s)
            return
        t = Table(title=f"{v.name}: tuned in {result.seconds:.1f} s (robust set: {robust}, "
                  f"{len(result.robust)} variations)")
        for col in ("stage", "parameters", "cost start -> tuned", "ISE start -> tuned",
                    "stable on all"):
            t.add_column(col)
        for st in s["stages"]:
            ise = ", ".join(f"{k} {st['ise_start'][k]:.4g} -> {st['ise'][k]:.4g}"
                            if st["ise"][k] is not None and st["ise_start"][k] is not None
                            else f"{k} unstable" for k in st["ise"])
            t.add_row(st["name"], ", ".join(f"{k}={val:.4g}" for k, val in st["parameters"].items()),
                      f"{st['cost_start']:.4g} -> {st['cost']:.4g}", ise,
                      "yes" if st["stable_everywhere"] else f"no: {', '.join(st['unstable_on'])}")
        out.print(t)
        m = Table(title="margins (linearised around hover)")
        for col in ("loop", "inner GM dB", "inner PM deg", "outer GM dB", "outer PM deg", "ok"):
            m.add_column(col)
        f = lambda x: "inf" if x is None else f"{x:.1f}"  # noqa: E731
        for loop, mm in result.margins.items():
            m.add_row(loop, f(mm["inner"]["gain_margin_db"]), f(mm["inner"]["phase_margin_deg"]),
                      f(mm["outer"]["gain_margin_db"]), f(mm["outer"]["phase_margin_deg"]),
                      "yes" if mm["inner"]["ok"] and mm["outer"]["ok"] else "[bold red]NO[/]")
        out.print(m)
        for n in result.notes:
            out.print(f"[yellow]note:[/] {escape(n)}", highlight=False)
        out.print(f"gains: {out_path}, report: {folder}/")

    _run(body)


# --------------------------------------------------------------------------------- demo
@app.command("demo")
def demo(
    vehicle: str = typer.Option("kruk", help="Bundled vehicle: kruk or falcon-v5."),
    out_dir: Path = typer.Option(Path("rotortune-demo"), "--out", help="Output folder."),
    firmware: str = typer.Option("px4", help="Flight stack to tune for and export to: px4 or "
                                 "ardupilot."),
    budget: int = typer.Option(8, min=0, max=200, help="Tuning budget (generations per stage)."),
    as_json: bool = typer.Option(False, "--json", help="Print one JSON summary on stdout."),
) -> None:
    """Run the whole method on a bundled reference vehicle.

    Fits every unit model from the vehicle's bundled bench files (with residual figures),
    estimates sensor noise and motor lag, builds the vehicle from the new models, simulates
    the full manoeuvre with the flight stack's stock gains, tunes in the flight stack's own
    controller structure (per axis, stand, merged), verifies against the bundled stand log
    (synthetic: a "true" vehicle that differs from the nominal one), calibrates, re-tunes the
    calibrated vehicle (the merged refinement of the per-axis result, in the full plant),
    exports the parameter file and writes the HTML report.

    Example:

      rotortune demo --vehicle falcon-v5 --firmware ardupilot --out falcon-demo
    """
    def body():
        import numpy as np

        from rotortune.bench.data import load_bench
        from rotortune.bench.lag import fit_motor_lag
        from rotortune.bench.noise import estimate_noise, write_noise_yaml
        from rotortune.bench.table import read_bench_file
        from rotortune.core.files import write_text_atomic
        from rotortune.airframe.effectiveness import summarize
        from rotortune.export import export
        from rotortune.propulsion.figure import residual_figure
        from rotortune.propulsion.fit import fit_unit
        from rotortune.propulsion.model_file import save_model
        from rotortune.pipeline.reference import (bench_files, reference_folder, reference_spec,
                                                  stand_log_path)
        from rotortune.report.html import collect, render
        from rotortune.core.runs import Run
        from rotortune.sim.run import simulate
        from rotortune.tuning.output import summary as tune_summary, write_gains, write_report
        from rotortune.tuning.procedure import tune
        from rotortune.airframe.vehicle import BUNDLED, Controller, load_vehicle
        from rotortune.verify.session import verify

        if vehicle not in BUNDLED:
            raise InputError(f"no bundled vehicle '{vehicle}' (bundled: {', '.join(BUNDLED)})",
                             field="--vehicle")
        if firmware not in ("px4", "ardupilot"):
            raise InputError("expected px4 or ardupilot", field="--firmware")
        src = reference_folder(vehicle)
        spec = reference_spec(vehicle)
        bench = src / "bench"
        log_path, log_columns = stand_log_path(vehicle)
        run = Run(out_dir, "demo", {"vehicle": vehicle, "firmware": firmware, "budget": budget},
                  [src / "vehicle.yaml", src / "synthetic.yaml", log_path])
        steps = 10
        with run:
            fits = {}
            for unit in spec["units"]:
                paths = [bench / f for f in bench_files(spec, unit)]
                done = run.step_done(f"fit-{unit}", [*paths, src / "synthetic.yaml"])
                if done is not None:  # a rerun: same bench files, model and figure still there
                    err.print(f"[1/{steps}] unit model '{unit}': unchanged since the last run")
                    run.reuse(f"fit-{unit}", done)
                    fits[unit] = done["summary"]
                    continue
                err.print(f"[1/{steps}] fitting unit model '{unit}' from {len(paths)} bench files")
                data = load_bench(paths)
                model = fit_unit(data, seed=spec["seed"])
                target = save_model(model, out_dir / "models" / f"{unit}.json")
                fig = residual_figure(model, data, out_dir / "figures" / f"fit-{unit}.png")
                fits[unit] = fit_summary(model, target, fig)
                run.step(f"fit-{unit}", [*paths, src / "synthetic.yaml"], [target, fig],
                         fits[unit])
            err.print(f"[2/{steps}] estimating sensor noise from bench/vibration.csv")
            noise = estimate_noise(read_bench_file(bench / "vibration.csv", require=()))
            run.step("noise", [bench / "vibration.csv"],
                     [write_noise_yaml(noise, out_dir / "noise.yaml")], noise.sensor_noise())
            err.print(f"[3/{steps}] fitting motor lag from bench/lag.csv")
            lag = fit_motor_lag(read_bench_file(bench / "lag.csv", require=("time",)))
            run.step("lag", [bench / "lag.csv"], [],
                     {"rise_s": lag.rise_s, "fall_s": lag.fall_s})
            err.print(f"[4/{steps}] loading the vehicle with the new models")
            write_text_atomic(out_dir / "vehicle.yaml",
                              (src / "vehicle.yaml").read_text(encoding="utf-8"))
            demo_vehicle = load_vehicle(out_dir / "vehicle.yaml")
            summary = summarize(demo_vehicle)
            write_text_atomic(out_dir / "vehicle-summary.json",
                              json.dumps(summary.to_dict(), indent=1) + "\n")
            run.step("vehicle", [src / "vehicle.yaml"],
                     [out_dir / "vehicle.yaml", out_dir / "vehicle-summary.json"])

            err.print(f"[5/{steps}] simulating the full manoeuvre with {firmware}'s stock gains")
            stock = Controller(structure=firmware, params={})
            before = simulate(demo_vehicle, "full-manoeuvre", stock, seed=1)
            before_fig = out_dir / "figures" / "full-manoeuvre-stock-gains.png"
            before.plot(before_fig)
            run.step("simulate-stock-gains", outputs=[before_fig])

            with err.status(f"[6/{steps}] tuning in {firmware}'s structure: per axis, stand, "
                            f"merged (budget {budget})"):
                tuned = tune(demo_vehicle, budget=budget, seed=0, structure=firmware)
            first = write_gains(tuned, demo_vehicle, out_dir / "gains-nominal.yaml", seed=0,
                                budget=budget, robust="cautious")
            run.step("tune", outputs=[first, *write_report(tuned, demo_vehicle,
                                                           out_dir / "tuning-report")])

            err.print(f"[7/{steps}] verifying against the bundled stand log ({log_path.name}, "
                      "synthetic: a \"true\" vehicle other than the nominal one) and "
                      "calibrating")
            checked = verify(demo_vehicle, log_path, columns=log_columns,
                             calibrate=("noise", "friction", "inertia", "lag"), seed=0)
            run.step("verify", [log_path], checked.write(out_dir / "verify"),
                     checked.calibration.to_dict())
            calibrated = load_vehicle(checked.calibration.path)

            with err.status(f"[8/{steps}] re-tuning the calibrated vehicle: merged refinement "
                            f"of the first result (budget {budget})"):
                retuned = tune(calibrated, stages="full", budget=budget, seed=0,
                               structure=firmware, start=tuned.controller)
            gains_file = write_gains(retuned, calibrated, out_dir / "gains.yaml", seed=0,
                                     budget=budget, robust="cautious")
            run.step("re-tune", [checked.calibration.path],
                     [gains_file, *write_report(retuned, calibrated,
                                                out_dir / "tuning-report-calibrated")])

            err.print(f"[9/{steps}] exporting the {firmware} parameter file")
            exported = export(gains_file, firmware, vehicle=calibrated)
            run.step("export", [gains_file], [p for p in (exported.path, exported.script) if p],
                     {"warnings": exported.warnings})

            err.print(f"[10/{steps}] simulating the full manoeuvre with the tuned gains; "
                      "writing the report")
            after = simulate(calibrated, "full-manoeuvre", retuned.controller, seed=1)
            stock_cal = simulate(calibrated, "full-manoeuvre", stock, seed=1)
            after_fig = out_dir / "figures" / "full-manoeuvre-tuned-gains.png"
            after.plot(after_fig)
            run.step("simulate-tuned-gains", outputs=[
                after_fig, after.to_csv(out_dir / "full-manoeuvre-tuned.csv")])
            axes = ("roll", "pitch", "yaw", "vertical")
            result = {"vehicle": vehicle, "firmware": firmware, "out": str(out_dir),
                      "fits": fits, "noise": noise.sensor_noise(),
                      "lag": {"rise_s": lag.rise_s, "fall_s": lag.fall_s},
                      "summary": summary.to_dict(),
                      "verify": checked.to_dict(),
                      "full_manoeuvre_ise": {
                          "stock_gains": {a: stock_cal.ise(a) for a in axes},
                          "tuned_gains": {a: after.ise(a) for a in axes},
                          "stable": [stock_cal.stable, after.stable]},
                      "tuning": tune_summary(tuned), "retuning": tune_summary(retuned),
                      "export": {"path": str(exported.path), "warnings": exported.warnings}}
            write_text_atomic(out_dir / "demo.json", json.dumps(result, indent=1) + "\n")
            run.add_output(out_dir / "demo.json")
            run.finish({"full_manoeuvre_ise": result["full_manoeuvre_ise"],
                        "margins_ok": all(m["inner"]["ok"] and m["outer"]["ok"]
                                          for m in retuned.margins.values())})
        report = write_text_atomic(out_dir / "report.html", render(collect(out_dir)))
        result["report"] = str(report)
        if as_json:
            _emit_json(result)
            return
        for unit, s in fits.items():
            out.rule(f"unit model: {unit}")
            _print_fit(s)
        out.rule("sensor noise and motor lag")
        out.print("sensors.noise: " + ", ".join(f"{k}: {v:.3g}" for k, v in
                                                noise.sensor_noise().items()))
        out.print(f"motor lag: rise {lag.rise_s * 1000:.1f} ms, fall {lag.fall_s * 1000:.1f} ms")
        out.rule("vehicle")
        print_vehicle(summary)
        out.rule("verification on the stand (synthetic log of a \"true\" vehicle)")
        cal = checked.calibration
        axis = checked.replay.axes[0]
        out.print(f"{axis} RMSE against the log: {np.rad2deg(cal.before.metrics[axis].rmse):.2f}"
                  f" deg before calibration, {np.rad2deg(cal.after.metrics[axis].rmse):.2f} deg "
                  "after; calibrated: " + ", ".join(f"{k} {v:.3g}" for k, v in cal.values.items()))
        out.rule("tuning")
        t = Table(title=f"full manoeuvre on the calibrated vehicle, ISE (noise seed 1); tuned "
                  f"in {tuned.seconds + retuned.seconds:.0f} s over {len(tuned.robust)} plant "
                  "variations")
        for col in ("axis", f"{firmware} stock gains", "tuned gains", "change"):
            t.add_column(col, justify="right" if col != "axis" else "left")
        for a in axes:
            b, c = stock_cal.ise(a), after.ise(a)
            unit = "m²·s" if a == "vertical" else "rad²·s"
            t.add_row(a, f"{b:.4g} {unit}", f"{c:.4g} {unit}", f"{100 * (c / b - 1):+.0f} %")
        out.print(t)
        ok = all(m["inner"]["ok"] and m["outer"]["ok"] for m in retuned.margins.values())
        out.print(f"margins GM >= 6 dB and PM >= 45 deg on every loop: {'yes' if ok else 'NO'}")
        for n in retuned.notes:
            out.print(f"[yellow]note:[/] {escape(n)}", highlight=False)
        out.print(f"\n{firmware} parameters: {exported.path}")
        out.print(f"report: {report}")
        out.print(f"all outputs in {out_dir}/ (gains.yaml, verify/, tuning-report*/, figures/, "
                  "models/)")

    _run(body)


# --------------------------------------------------------------------------------- init
class Source(str, Enum):
    kruk = "kruk"
    falcon_v5 = "falcon-v5"
    blank = "blank"


@app.command("init")
def init_cmd(
    folder: Path = typer.Argument(..., help="New project folder (must not exist or be empty)."),
    source: Source = typer.Option(Source.blank, "--from", help="Start from a bundled vehicle "
                                  "(kruk, falcon-v5: vehicle file, bench files, models) or "
                                  "from a blank, commented template."),
    as_json: bool = typer.Option(False, "--json", help="Print one JSON summary on stdout."),
) -> None:
    """Make a project folder to fill in: vehicle.yaml, bench/, logs/, models/, README.md.

    Examples:

      rotortune init my-uav --from kruk

      rotortune init my-uav            # blank template: fill in every FILL IN
    """
    def body():
        from rotortune.pipeline.project import init_project

        made = init_project(folder, source.value)
        files = sorted(p.relative_to(made).as_posix() for p in made.rglob("*") if p.is_file())
        if as_json:
            _emit_json({"folder": str(made), "from": source.value, "files": files})
            return
        out.print(f"project folder {made}/ from {source.value}: {len(files)} files")
        out.print(f"next: read {made / 'README.md'}, then rotortune vehicle show "
                  f"{made / 'vehicle.yaml'}")

    _run(body)


# ------------------------------------------------------------------------------- report
@app.command("report")
def report_cmd(
    runs: Path = typer.Argument(..., help="Folder of runs, e.g. a 'rotortune demo --out DIR' "
                                "folder or a project's runs/."),
    out_path: Optional[Path] = typer.Option(None, "--out", help="HTML file to write "
                                            "[default: RUNS/report.html]."),
    as_json: bool = typer.Option(False, "--json", help="Print one JSON summary on stdout."),
) -> None:
    """Write one self-contained HTML report of the runs in a folder (figures embedded).

    Vehicle summary and geometry, unit fits with residuals, noise, every tuning stage with
    its figures and margins, simulations, verification and exported parameters: whatever
    the folder holds, found through the runs' run.json manifests.

    Examples:

      rotortune report rotortune-demo

      rotortune report runs/ --out report.html --json
    """
    def body():
        from rotortune.report.html import collect, render
        from rotortune.core.files import write_text_atomic

        with err.status("collecting runs and rendering the report"):
            content = collect(runs)
            target = write_text_atomic(out_path or runs / "report.html", render(content))
        if as_json:
            _emit_json({"report": str(target), "sections": content.sections(),
                        "notes": content.notes})
            return
        for n in content.notes:
            out.print(f"[yellow]note:[/] {escape(n)}", highlight=False, soft_wrap=True)
        s = content.sections()
        out.print(f"report: {target} ({s['runs']} runs, {s['fits']} unit fits, "
                  f"{s['tunings']} tunings, {s['verifications']} verifications, "
                  f"{s['params']} parameter files)")

    _run(body)


# ------------------------------------------------------------------------------- export
class FirmwareFormat(str, Enum):
    px4 = "px4"
    ardupilot = "ardupilot"


@app.command("export")
def export_cmd(
    gains: Path = typer.Argument(..., help="Gains file tuned in the px4 or ardupilot structure."),
    fmt: FirmwareFormat = typer.Option(..., "--format", help="px4 (QGroundControl .params) or "
                                       "ardupilot (.param)."),
    vehicle: Optional[str] = typer.Option(None, help="Vehicle file or bundled name; default "
                                          "the gains file's provenance.vehicle."),
    out_path: Optional[Path] = typer.Option(None, "--out", help="File to write [default: the "
                                            "gains file with .params / .param]."),
    clamp: bool = typer.Option(False, help="Clamp values outside the firmware's documented "
                               "ranges (with a warning) instead of refusing them."),
    as_json: bool = typer.Option(False, "--json", help="Print one JSON summary on stdout."),
) -> None:
    """Write the firmware parameter file: tuned gains plus the vehicle's derived parameters.

    Derived: rotor geometry and CT/KM (PX4) or frame and motor factors (ArduPilot), the one
    global thrust curve with each unit's remaining error, battery compensation, hover.

    Examples:

      rotortune export kruk-px4-gains.yaml --format px4 --out kruk.params

      rotortune export gains.yaml --format ardupilot --vehicle vehicle.yaml --json
    """
    def body():
        from rotortune import export

        result = export(gains, fmt.value, vehicle=vehicle, out=out_path, clamp=clamp)
        if as_json:
            _emit_json(result.to_dict())
            return
        fit = result.derived.fit
        t = Table(title=f"{fit.parameter} = {fit.value:.3f}: remaining error per unit")
        for col in ("unit", "kind", "RMS", "max", f"own {fit.parameter}"):
            t.add_column(col, justify="left" if col in ("unit", "kind") else "right")
        for u in fit.units:
            t.add_row(u.unit, u.kind,
                      f"{u.rms_n:.3f} N ({u.rms_pct:.1f} %)",
                      f"{u.max_n:.3f} N ({u.max_pct:.1f} %)", f"{u.own_value:.3f}")
        out.print(t)
        _print_notes(result.derived.notes)
        for w in result.warnings:
            out.print(f"[yellow]warning:[/] {escape(w)}", highlight=False, soft_wrap=True)
        out.print(f"{len(result.params)} parameters written to {result.path}"
                  + (f", motor matrix script to {result.script}" if result.script else ""))

    _run(body)


@app.command("params")
def params_cmd(
    file: Path = typer.Argument(..., help="A .params (QGroundControl), .param (ArduPilot, "
                                "Mission Planner) file, or a .ulg / .bin log."),
    all_: bool = typer.Option(False, "--all", help="Every parameter, not only those "
                              "rotortune reads."),
    as_json: bool = typer.Option(False, "--json", help="Print one JSON summary on stdout."),
) -> None:
    """Show the firmware parameters in a parameter file or a log, checked against the ranges.

    Examples:

      rotortune params flight.ulg

      rotortune params copter.param --all --json
    """
    def body():
        from rotortune.firmware import read_params, spec

        firmware, params = read_params(file)
        known = {k: v for k, v in params.items() if spec(firmware, k) is not None}
        shown = params if all_ else known
        outside = [k for k, v in known.items() if not spec(firmware, k).in_range(v)]
        if as_json:
            _emit_json({"file": str(file), "firmware": firmware, "count": len(params),
                        "params": shown, "outside_range": outside})
            return
        t = Table(title=f"{file.name}: {firmware}, {len(params)} parameters, "
                  f"{len(known)} known to rotortune")
        for col in ("name", "value", "range", "description"):
            t.add_column(col)
        for k in sorted(shown):
            s = spec(firmware, k)
            t.add_row(k, f"{shown[k]:g}", "" if s is None else s.range_text(),
                      "" if s is None else s.description + (" [OUTSIDE RANGE]"
                                                             if k in outside else ""))
        out.print(t)

    _run(body)


# ------------------------------------------------------------------------------- verify
class ReplayPlant(str, Enum):
    stand = "stand"
    full = "full"


@app.command("verify")
def verify_cmd(
    vehicle: str = typer.Argument(..., help="vehicle.yaml, or a bundled name: kruk, falcon-v5."),
    log: Path = typer.Option(..., "--log", help="The recording: PX4 .ulg, ArduPilot .bin or CSV."),
    gains: Optional[Path] = typer.Option(None, help="Gains file the vehicle flew (a "
                                         "'controller:' section); default the log's "
                                         "parameters, else the vehicle file's."),
    plant: ReplayPlant = typer.Option(ReplayPlant.stand, help="Replay on the stand or the "
                                      "full plant."),
    axis: Optional[str] = typer.Option(None, help="Axis to compare (roll, pitch, yaw, "
                                       "vertical); default every replayed axis."),
    window: Optional[str] = typer.Option(None, help="Part of the log, T0:T1 in seconds."),
    calibrate: Optional[str] = typer.Option(None, help="Fit these to the log: "
                                            "noise,friction,inertia,lag; writes "
                                            "<vehicle>.calibrated.yaml beside the vehicle file."),
    columns: Optional[str] = typer.Option(None, help="Column mapping of a CSV log."),
    seed: int = typer.Option(0, help="Noise seed of the simulation."),
    out_dir: Path = typer.Option(Path("runs/verify"), "--out", help="Folder for "
                                 "comparison.csv, comparison.png and verify.json."),
    as_json: bool = typer.Option(False, "--json", help="Print verify.json on stdout."),
) -> None:
    """Replay a stand or flight log in simulation and compare; optionally calibrate.

    Examples:

      rotortune verify kruk --log stand.csv --columns "time=t:s,pitch_sp=sp:deg,pitch=p:deg"

      rotortune verify vehicle.yaml --log flight.ulg --gains gains.yaml --plant full --window 10:40

      rotortune verify vehicle.yaml --log stand.csv --columns ... --calibrate friction,lag,noise
    """
    def body():
        from rotortune.core.runs import Run, vehicle_inputs
        from rotortune.verify import verify
        from rotortune.verify.calibrate import parse_params
        from rotortune.verify.replay import parse_window

        v = load_vehicle_arg(vehicle)
        params = parse_params(calibrate)
        with err.status("replaying" + (" and calibrating" if params else "")):
            result = verify(v, log, gains=gains, plant=plant.value, axis=axis,
                            window=parse_window(window), calibrate=params, columns=columns,
                            seed=seed, out=out_dir)
        run = Run(out_dir, "verify", {"vehicle": vehicle, "log": log, "gains": gains,
                                      "plant": plant, "axis": axis, "window": window,
                                      "calibrate": calibrate, "columns": columns,
                                      "seed": seed},
                  vehicle_inputs(v) + [log] + ([gains] if gains is not None else []))
        with run:
            run.step("verify", outputs=result.write(out_dir))
        d = result.to_dict()
        run.finish({"stable": d["comparison"]["stable"], "axes": d["comparison"]["axes"]})
        if as_json:
            _emit_json(d)
            return
        c = result.comparison
        state = "[green]stable[/]" if c.stable else "[bold red]UNSTABLE: diverged, stopped early[/]"
        out.print(f"{v.name} replaying {log.name} on the {d['plant']} plant: {state}, "
                  f"{c.steps} of {len(c.time)} steps", highlight=False)
        t = Table(title="real against simulated")
        for col in ("axis", "RMSE", "correlation", "delay ms", "overshoot real / sim"):
            t.add_column(col)

        def pct(x):
            return "-" if x is None else f"{100 * x:.1f} %"

        for a, m in d["comparison"]["axes"].items():
            unit = "m" if a == "vertical" else "deg"
            t.add_row(a, f"{m['rmse_' + unit]:.3g} {unit}" if m["rmse"] is not None else "-",
                      "-" if m["correlation"] is None else f"{m['correlation']:.3f}",
                      "-" if m["delay_s"] is None else f"{1e3 * m['delay_s']:.0f}",
                      f"{pct(m['overshoot_real'])} / {pct(m['overshoot_simulated'])}")
        out.print(t)
        cal = d.get("calibration")
        if cal:
            out.print(f"calibrated ({', '.join(cal['params'])}) in {cal['wall_s']:.1f} s, "
                      f"{cal['evaluations']} simulations:", highlight=False)
            for k, val in cal["values"].items():
                out.print(f"  {k}: {cal['nominal'][k]} -> {val}", highlight=False)
            for a in cal["after"]:
                unit = "m" if a == "vertical" else "deg"
                out.print(f"  {a} RMSE (no noise) {cal['before'][a]['rmse_' + unit]:.3g} -> "
                          f"{cal['after'][a]['rmse_' + unit]:.3g} {unit}", highlight=False)
            out.print(f"calibrated vehicle: {cal['vehicle_file']}", highlight=False)
            _print_notes(cal["notes"])
        _print_notes(d["notes"])
        out.print(f"comparison: {out_dir / 'comparison.csv'}, figure: "
                  f"{out_dir / 'comparison.png'}, numbers: {out_dir / 'verify.json'}")

    _run(body)


def load_vehicle_arg(vehicle: str):
    """The vehicle a command names (file or bundled name)."""
    from rotortune.airframe.vehicle import load_vehicle

    return load_vehicle(vehicle)


def main() -> None:
    """Entry point of the ``rotortune`` script."""
    app()


if __name__ == "__main__":
    main()
