"""The ``rotortune`` command line: parses arguments, calls the library, prints the result.

Every command prints one JSON object on stdout with ``--json``, progress and tables
otherwise (drawn by `rotortune.report.terminal` from the same summaries the HTML report
shows); exit code 0 on success, 1 for a problem with the user's input (one message, no
traceback), 2 for bad usage. The work itself is in `rotortune.pipeline`.
"""
from __future__ import annotations

import errno
import json
import sys

try:  # Ctrl-C while the imports load (the first second or so): one line, no traceback
    from collections.abc import Callable, Iterator
    from contextlib import contextmanager
    from enum import StrEnum
    from pathlib import Path
    from typing import Any

    import typer
    from rich.console import Console
    from rich.markup import escape

    from rotortune._version import __version__
    from rotortune.airframe.effectiveness import summarize
    from rotortune.airframe.vehicle import load_vehicle
    from rotortune.bench.table import ColumnMap
    from rotortune.control.gains import resolve_controller
    from rotortune.core.errors import InputError
    from rotortune.core.files import write_text_atomic
    from rotortune.export import export
    from rotortune.logs import read_log
    from rotortune.pipeline.bench import fit_files, lag_from_file, noise_from_file
    from rotortune.pipeline.check import check_to_folder
    from rotortune.pipeline.demo import run_demo
    from rotortune.pipeline.parameters import params_summary
    from rotortune.pipeline.progress import LineProgress
    from rotortune.pipeline.project import init_project
    from rotortune.pipeline.simulation import simulate_to_folder
    from rotortune.pipeline.sweep import sweep_to_folder
    from rotortune.pipeline.tuning import tune_to_folder
    from rotortune.pipeline.verification import verify_to_folder
    from rotortune.propulsion.model_file import load_model
    from rotortune.propulsion.query import model_point
    from rotortune.report.bench_summary import fit_section, lag_section, noise_section
    from rotortune.report.check_summary import check_section
    from rotortune.report.demo_summary import demo_sections
    from rotortune.report.failure_summary import failure_section
    from rotortune.report.filters_summary import filters_section
    from rotortune.report.firmware_summary import export_section, params_section
    from rotortune.report.html import collect, render
    from rotortune.report.log_summary import log_section, verification_section
    from rotortune.report.model_summary import point_section
    from rotortune.report.sim_summary import simulation_section
    from rotortune.report.sweep_summary import sweep_section
    from rotortune.report.terminal import print_section
    from rotortune.report.tuning_summary import tuning_section
    from rotortune.report.vehicle_summary import vehicle_section
    from rotortune.report.verdict import verdict_section
    from rotortune.report.vibration_summary import vibration_section
    from rotortune.sim.failure import MAX_DESCENT_M_S, MAX_HEIGHT_LOST_M, failure_report
    from rotortune.tuning.filters import propose_filters, write_notched_gains
    from rotortune.tuning.vibration import vibration_analysis
    from rotortune.ui.session import Session
    from rotortune.verify.calibrate import parse_params
    from rotortune.verify.replay import parse_window
except KeyboardInterrupt:
    sys.stderr.write("interrupted\n")
    raise SystemExit(130) from None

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
model_app = typer.Typer(no_args_is_help=True, help="Unit-model files: evaluate one at a "
                        "point.")
app.add_typer(model_app, name="model")

# Tables stay readable when piped to a file (rich would otherwise assume 80 columns).
out = Console(width=None if sys.stdout.isatty() else 160)
err = Console(stderr=True)


class Kind(StrEnum):
    single = "single"
    coaxial = "coaxial"


class Family(StrEnum):
    auto = "auto"
    polynomial = "polynomial"
    takagi_sugeno = "takagi-sugeno"


def _version(value: bool) -> None:
    if value:
        out.print(f"rotortune {__version__}", highlight=False)
        raise typer.Exit(0)


@app.callback()
def _root(version: bool = typer.Option(False, "--version", is_eager=True, callback=_version,
                                       help="Print the version and exit.")) -> None:
    """Pre-flight PID tuning for multirotors with single and coaxial units."""


def _os_error_message(exc: OSError) -> str:
    """One line for a failed read or write: the path and what went wrong."""
    path = exc.filename if exc.filename is not None else exc.filename2
    what = {
        errno.EACCES: "permission denied (is the folder read-only?)",
        errno.EPERM: "operation not permitted",
        errno.EROFS: "the file system is read-only",
        errno.EISDIR: "is a directory, where a file is expected",
        errno.ENOTDIR: "a part of the path is a file, where a folder is expected",
        errno.EEXIST: "already exists",
        errno.ENOSPC: "no space left on the device",
        errno.EDQUOT: "disk quota exceeded",
        errno.ENOENT: "no such file or folder",
    }.get(exc.errno or -1) or (exc.strerror or str(exc))
    if exc.errno == errno.EEXIST and path is not None and Path(path).is_file():
        what = "is a file, where a folder is expected"
    return f"{path}: {what}" if path is not None else f"cannot write: {what}"


def _fail(message: str) -> None:
    err.print(f"[bold red]error:[/] {escape(message)}", highlight=False, soft_wrap=True)
    raise typer.Exit(1) from None


#: The flag that gives each Python parameter an `InputError` of the library can name (the
#: library names its parameters, never a flag); one table for every command, as no parameter
#: name is given by two flags.
FLAGS = {
    "axis": "--axis", "budget": "--budget", "calibrate": "--calibrate", "columns": "--columns",
    "duty": "--duty", "firmware": "--firmware", "gains": "--gains", "logs": "--log",
    "loops": "--axis", "motor_poles": "--motor-poles", "open_loop": "--open-loop",
    "out": "--out", "overrides": "--set", "params": "--calibrate", "plant": "--plant",
    "rate_hz": "--rate-hz", "robust": "--robust", "rotor": "--motor", "samples": "--samples",
    "scenario": "--scenario", "scheduler": "--scheduler", "sets": "--set", "source": "--from",
    "step_at_s": "--step-at", "structure": "--structure",
    "torque_per_thrust": "--torque-per-thrust", "unit": "--unit", "vehicle": "--vehicle",
    "voltage": "--voltage", "voltage_v": "--voltage", "window": "--window",
    "workers": "--workers",
}


def _message(exc: InputError) -> str:
    """An input error as the command line says it: a parameter named by its flag, the
    field inside it after the flag (``field '--set roll.rate.p'``)."""
    flag = FLAGS.get(exc.parameter or "")
    if flag is None:
        return str(exc)
    field = flag if exc.field is None else f"{flag} {exc.field}"
    return str(InputError(exc.message, file=exc.file, line=exc.line, column=exc.column,
                          field=field))


def _run(fn: Callable[[], Any]) -> None:
    """Run a command body; input problems and failed reads or writes (a read-only folder,
    a directory where a file is expected, a full disk) become one message and exit code 1."""
    try:
        fn()
    except InputError as exc:
        _fail(_message(exc))
    except OSError as exc:
        _fail(_os_error_message(exc))
    except KeyboardInterrupt:
        err.print("interrupted: no output was left half-written")
        raise typer.Exit(130) from None


def _emit_json(obj: dict) -> None:
    sys.stdout.write(json.dumps(obj, indent=1, allow_nan=False) + "\n")


def _show(*sections, rule: bool = False) -> None:
    """Print summary sections on stdout (under a rule with each title when `rule`)."""

    for s in sections:
        print_section(out, s, rule=rule)


@contextmanager
def _spinner(first: str, log_steps: bool = False) -> Iterator[Callable[[int, int, str], None]]:
    """Progress on stderr and the ``progress(step, total, message)`` callback that moves it:
    on a terminal a bar over the steps (with `log_steps` each step, and each topic within
    one, is also printed as a ``[step/total]`` line), otherwise timestamped lines with a
    heartbeat (a log, CI)."""

    if not err.is_terminal:
        def write(line: str) -> None:
            sys.stderr.write(line)
            sys.stderr.flush()

        with LineProgress(write) as lines:
            lines(0, 0, first)
            yield lines
        return
    from rich.progress import BarColumn, Progress, SpinnerColumn, TextColumn, TimeElapsedColumn

    columns = (SpinnerColumn(), TextColumn("{task.description}"), BarColumn(bar_width=20),
               TextColumn("{task.completed}/{task.total}"), TimeElapsedColumn())
    with Progress(*columns, console=err, transient=True) as bar:
        task = bar.add_task(escape(first), total=None)
        topic: list[tuple[int, str]] = []

        def progress(step: int, total: int, message: str) -> None:
            # a line per step and per topic in it (the message up to its first ':')
            if log_steps and topic[-1:] != [(step, message.partition(":")[0])]:
                bar.console.print(f"[{step}/{total}] {escape(message)}", highlight=False)
                topic[:] = [(step, message.partition(":")[0])]
            bar.update(task, completed=max(step - 1, 0), total=total,
                       description=escape(message))

        yield progress


def _numbers(text: str, n: int, field: str, kind=float) -> tuple:
    try:
        values = tuple(kind(v) for v in text.split(","))
    except ValueError:
        raise InputError(f"'{text}' is not {n} comma-separated numbers", field=field) from None
    if len(values) != n:
        raise InputError(f"expected {n} comma-separated values, got {len(values)}",
                         field=field)
    return values


def _columns(text: str | None):
    return None if text is None else ColumnMap.parse(text)


def _print_fit(s: dict, rule: bool = False) -> None:
    _show(fit_section(s), rule=rule)
    out.print(f"model written to {escape(s['model'])}" + (
        f", figure to {escape(s['figure'])}" if s["figure"] else ""), highlight=False)


# ---------------------------------------------------------------------------- bench fit
@bench_app.command("fit")
def bench_fit(
    files: list[Path] = typer.Argument(..., help="Bench CSV files of one unit (one per battery "
                                       "voltage or run)."),
    kind: Kind | None = typer.Option(None, help="single or coaxial; detected if omitted."),
    orders: str | None = typer.Option(None, help="Polynomial orders, e.g. 3,1 (single) or "
                                         "3,3,1 (coaxial)."),
    family: Family = typer.Option(Family.auto, help="Model family; auto picks by held-out "
                                  "error for coaxial units."),
    rules: int = typer.Option(6, min=2, max=16, help="Fuzzy rules of the Takagi-Sugeno model."),
    columns: str | None = typer.Option(None, help="Column mapping for non-Tyto tables: "
                                          "'esc=PWM:us,thrust=F:kgf,voltage=V:V' or a YAML "
                                          "file."),
    pwm_range: str | None = typer.Option(None, help="ESC signal of duty 0 and 1, us "
                                            "[default: 1000,2000, or inferred from data "
                                            "consistently beyond 2000 us]."),
    torque_per_thrust: float | None = typer.Option(None, help="For files without a torque "
                                                      "column: each rotor's reaction torque "
                                                      "per thrust, N·m per N (assumed)."),
    motor_poles: int | None = typer.Option(None, help="The motor's magnet poles, where the "
                                           "speed column is electrical rpm (ESC telemetry "
                                           "eRPM): the rotor turns at rpm / (poles / 2)."),
    out_path: Path | None = typer.Option(None, "--out", help="Model file to write "
                                            "[default: <first file>.model.json here]."),
    report: Path | None = typer.Option(None, help="Also draw the residual figure (PNG)."),
    seed: int = typer.Option(0, help="Seed of the Takagi-Sugeno start and CV folds."),
    as_json: bool = typer.Option(False, "--json", help="Print one JSON summary on stdout."),
) -> None:
    """Fit a unit model (thrust, torque, current vs duty and voltage) to bench files.

    Examples:

      rotortune bench fit bench/front_22v.csv bench/front_25v.csv --out models/front.json

      rotortune bench fit coax_*.csv --kind coaxial --report coax-fit.png --json
    """
    def body():
        pwm = _numbers(pwm_range, 2, "--pwm-range") if pwm_range is not None else None
        order_t = _numbers(orders, len(orders.split(",")), "--orders", int) if orders else None
        with _spinner("reading bench files") as progress:
            summary = fit_files(files, out_path,
                                kind=kind.value if kind else None, family=family.value,
                                orders=order_t, rules=rules, pwm_us=pwm,
                                columns=_columns(columns), figure=report, seed=seed,
                                progress=progress, torque_per_thrust=torque_per_thrust,
                                motor_poles=motor_poles)
        if as_json:
            _emit_json(summary)
        else:
            _print_fit(summary)

    _run(body)


# -------------------------------------------------------------------------- bench noise
@bench_app.command("noise")
def bench_noise(
    file: Path = typer.Argument(..., help="Bench or stand log with IMU columns."),
    columns: str | None = typer.Option(None, help="Column mapping for non-Tyto tables."),
    out_path: Path | None = typer.Option(None, "--out", help="Write the noise as YAML "
                                            "(with --vehicle: the updated vehicle file)."),
    vehicle: str | None = typer.Option(None, help="Vehicle file (or bundled name) to copy "
                                          "to --out with its sensors.noise replaced."),
    as_json: bool = typer.Option(False, "--json", help="Print one JSON summary on stdout."),
) -> None:
    """Estimate measurement-noise standard deviations from IMU columns, per throttle level.

    Examples:

      rotortune bench noise bench/vibration.csv --out noise.yaml

      rotortune bench noise bench/vibration.csv --vehicle vehicle.yaml --out vehicle-noise.yaml
    """
    def body():
        summary = noise_from_file(file, columns=_columns(columns), out=out_path, vehicle=vehicle)
        if as_json:
            _emit_json(summary)
        else:
            _show(noise_section(summary))

    _run(body)


# ---------------------------------------------------------------------------- bench lag
@bench_app.command("lag")
def bench_lag(
    file: Path = typer.Argument(..., help="ESC step test sampled at 20 Hz or more."),
    columns: str | None = typer.Option(None, help="Column mapping for non-Tyto tables."),
    signal: str = typer.Option("auto", help="Response column: auto, rpm, rpm_optical or "
                               "thrust_n."),
    step_at: str | None = typer.Option(None, help="Step time(s) in s, e.g. 0.5 or 0.5,2.5, "
                                          "for a recording without the command column."),
    invert: bool = typer.Option(False, help="The reading falls as thrust rises (a load "
                                "cell in compression): fit its negative."),
    rate_hz: float | None = typer.Option(None, help="Sample rate of a recording without a "
                                            "time column, Hz."),
    as_json: bool = typer.Option(False, "--json", help="Print one JSON summary on stdout."),
) -> None:
    """Fit first-order motor/ESC rise and fall time constants and the dead time to a step test.

    Examples:

      rotortune bench lag bench/steps.csv --json

      rotortune bench lag loadcell.txt --rate-hz 1000 --step-at 0.5,2.5 --invert
    """
    def body():
        steps = (_numbers(step_at, len(step_at.split(",")), "--step-at")
                 if step_at is not None else None)
        summary = lag_from_file(file, columns=_columns(columns), signal=signal,
                                step_at_s=steps, invert=invert, rate_hz=rate_hz)
        if as_json:
            _emit_json(summary)
        else:
            _show(lag_section(summary))

    _run(body)


# --------------------------------------------------------------------------- model eval
@model_app.command("eval")
def model_eval(
    file: Path = typer.Argument(..., help="A unit-model JSON file (bench fit's output)."),
    duty: str = typer.Option(..., help="Duty in [0, 1]: U for a single unit, U,L (upper, "
                             "lower) for a coaxial one."),
    voltage: float = typer.Option(..., help="Supply voltage, V."),
    as_json: bool = typer.Option(False, "--json", help="Print one JSON object on stdout."),
) -> None:
    """Evaluate a unit model at one point: thrust, torque, current, rotor speed, and whether
    (and why) the point lies beyond the bench data.

    Examples:

      rotortune model eval models/coaxial.json --duty 0.6,0.4 --voltage 23.1

      rotortune model eval models/front.json --duty 0.55 --voltage 25.2 --json
    """
    def body():
        point = model_point(load_model(file), _numbers(duty, len(duty.split(",")), "--duty"),
                            voltage)
        if as_json:
            _emit_json(point)
        else:
            _show(point_section(point))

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
        summary = summarize(load_vehicle(file)).to_dict()
        if as_json:
            _emit_json(summary)
        else:
            _show(vehicle_section(summary))

    _run(body)


class Rotor(StrEnum):
    UPPER = "upper"  # upper-case names: str.upper and str.lower are methods
    LOWER = "lower"


@vehicle_app.command("failure")
def vehicle_failure(
    file: str = typer.Argument(..., help="vehicle.yaml, or a bundled name: kruk, falcon-v5."),
    unit: str | None = typer.Option(None, help="Only this unit's motor(s)."),
    motor: Rotor | None = typer.Option(None, help="Of a coaxial unit: only its upper or "
                                       "lower rotor."),
    gains: str | None = typer.Option(None, help="Gains file, .params/.param or log to fly "
                                     "the failure with (default: the vehicle file's)."),
    max_height_lost_m: float = typer.Option(MAX_HEIGHT_LOST_M, min=0.0, help="Survived: "
                                            "less height lost after the failure than "
                                            "this, m."),
    max_descent_m_s: float = typer.Option(MAX_DESCENT_M_S, min=0.0, help="Survived: "
                                          "descending slower than this at the end (the "
                                          "last second), m/s."),
    as_json: bool = typer.Option(False, "--json", help="Print one JSON summary on stdout."),
) -> None:
    """One motor out: for each single-motor failure, whether the vehicle can still hover at
    full and empty battery (yaw held, or spinning), the authority left per axis, and the
    failure simulated in hover with the gains: upright or not, tilt, height lost, yaw, and
    whether it survives (upright, level again, less than --max-height-lost-m lost, descending
    slower than --max-descent-m-s at the end, the run stable) or why not.

    Examples:

      rotortune vehicle failure kruk

      rotortune vehicle failure kruk --unit front --motor lower --gains gains.yaml --json
    """
    def body():
        summary = failure_report(load_vehicle(file), gains, unit=unit,
                                 rotor=motor.value if motor else None,
                                 max_height_lost_m=max_height_lost_m,
                                 max_descent_m_s=max_descent_m_s)
        if as_json:
            _emit_json(summary)
        else:
            _show(failure_section(summary))

    _run(body)


# ----------------------------------------------------------------------------- log info
@log_app.command("info")
def log_info(
    file: Path = typer.Argument(..., help="A PX4 .ulg, an ArduPilot .bin or a CSV log."),
    columns: str | None = typer.Option(None, help="Column mapping of a CSV log, e.g. "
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
        d = read_log(file, columns).to_dict()
        if as_json:
            _emit_json(d)
        else:
            _show(log_section(d))

    _run(body)


# ---------------------------------------------------------------------------------- sim
class Plant(StrEnum):
    axis = "axis"
    stand = "stand"
    full = "full"


class Axis(StrEnum):
    roll = "roll"
    pitch = "pitch"
    yaw = "yaw"
    vertical = "vertical"


class Voltage(StrEnum):
    constant = "constant"
    sag = "sag"
    linear = "linear"


@app.command("sim")
def sim(
    vehicle: str = typer.Argument(..., help="vehicle.yaml, or a bundled name: kruk, falcon-v5."),
    scenario: str = typer.Option(..., help="Builtin scenario (roll-step, pitch-doublet, "
                                 "yaw-step, climb-step, full-manoeuvre) or a scenario file."),
    gains: Path | None = typer.Option(None, help="Gains file (a 'controller:' section), "
                                         "or the gains a vehicle flew: a PX4/ArduPilot "
                                         ".params/.param file or a .ulg/.bin log; default "
                                         "the vehicle file's."),
    plant: Plant | None = typer.Option(None, help="Plant; default the scenario's, else axis."),
    axis: Axis | None = typer.Option(None, help="Axis of the axis plant: roll, pitch, yaw, "
                                        "vertical; default the scenario's."),
    seed: int = typer.Option(0, help="Noise seed."),
    noise: bool = typer.Option(True, help="Add the vehicle's sensor noise."),
    substeps: int = typer.Option(4, min=1, max=64, help="Physics sub-steps per control step."),
    motor_lag: str | None = typer.Option(None, help="Motor lag 'RISE,FALL' in seconds."),
    voltage: Voltage = typer.Option(Voltage.constant, help="Battery: constant, sag or "
                                    "linear."),
    out_dir: Path = typer.Option(Path("runs/sim"), "--out", help="Folder for trajectory.csv "
                                 "and trajectory.png."),
    sample: Path | None = typer.Option(None, help="A sample of rotortune check "
                                          "(worst-NNNNN.json in its folder): fly that "
                                          "sample's plant, as the check flew it."),
    as_json: bool = typer.Option(False, "--json", help="Print one JSON summary on stdout."),
) -> None:
    """Simulate a vehicle with its gains on a scenario; write the trajectory and a figure.

    Examples:

      rotortune sim kruk --scenario roll-step

      rotortune sim vehicle.yaml --scenario my-test.yaml --gains gains.yaml --plant full --json

      rotortune sim kruk --scenario full-manoeuvre --sample runs/check/worst-00042.json
    """
    def body():
        lag = _numbers(motor_lag, 2, "--motor-lag") if motor_lag else None
        with _spinner("simulating"):
            summary = simulate_to_folder(vehicle, scenario, gains, out=out_dir,
                                         plant=plant.value if plant else None,
                                         axis=axis.value if axis else None,
                                         seed=seed, noise=noise, substeps=substeps,
                                         motor_lag=lag, voltage=voltage.value,
                                         sample=sample)
        if as_json:
            _emit_json(summary)
            return
        _show(simulation_section(summary))
        out.print(f"trajectory: {summary['files']['trajectory']}, figure: "
                  f"{summary['files']['figure']}", highlight=False)

    _run(body)


# -------------------------------------------------------------------------------- check
@contextmanager
def _sample_bar(first: str) -> Iterator[Callable[[int, int, str], None]]:
    """A bar of samples done / total with the time left (timestamped lines when stderr is
    not a terminal); the ``progress(done, total, message)`` callback that moves it."""

    if not err.is_terminal:
        def write(line: str) -> None:
            sys.stderr.write(line)
            sys.stderr.flush()

        import time

        start = time.monotonic()

        def report(done: int, total: int, message: str) -> None:
            spent = time.monotonic() - start
            if done >= total:  # its own topic: the last line is always written
                lines(0, 0, f"all {total} samples done in {spent:.0f} s")
                return
            left = f", {spent * (total - done) / done:.0f} s left" if done else ""
            lines(0, 0, f"samples: {done}/{total} done{left}")

        with LineProgress(write) as lines:
            lines(0, 0, first)
            yield report
        return
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    with Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                  TimeElapsedColumn(), TextColumn("left"), TimeRemainingColumn(),
                  console=err, transient=True) as bar:
        task = bar.add_task(escape(first), total=None)
        yield lambda done, total, message: bar.update(task, completed=done, total=total,
                                                      description="samples")


@app.command("check")
def check_cmd(
    vehicle: str = typer.Argument(..., help="vehicle.yaml, or a bundled name: kruk, falcon-v5."),
    gains: Path | None = typer.Option(None, help="Gains file (a 'controller:' section), or a "
                                         "PX4/ArduPilot .params/.param file or log; default "
                                         "the vehicle file's."),
    samples: int = typer.Option(1000, min=1, help="Random plants to fly."),
    scenario: str = typer.Option("full-manoeuvre", help="Builtin scenario or a scenario file "
                                 "(flown on the full plant)."),
    seed: int = typer.Option(0, help="Seed of the draws: sample i comes from (seed, i)."),
    scheduler: str | None = typer.Option(None, help="A running Dask scheduler, "
                                            "tcp://HOST:PORT [default: a local cluster]."),
    workers: int | None = typer.Option(None, min=0, help="Local worker processes, one "
                                          "thread each [default: one per core]; 0: in this "
                                          "process, without Dask."),
    margins: bool = typer.Option(True, help="Every sample's loop margins too (about as long "
                                 "again as its run)."),
    out_dir: Path = typer.Option(Path("runs/check"), "--out", help="Folder for check.json, "
                                 "samples.csv, histograms.png and the worst samples."),
    as_json: bool = typer.Option(False, "--json", help="Print the certificate as JSON."),
) -> None:
    """Monte Carlo safety certificate of gains: fly random plants beyond the tuning's robust
    set (docs/campaigns.md) and count how many fly.

    Examples:

      rotortune check kruk --gains gains.yaml --samples 10000

      rotortune check kruk --gains gains.yaml --samples 2000 --scheduler tcp://10.0.0.5:8786 --json
    """
    def body():
        with _sample_bar("starting the workers") as progress:
            cert = check_to_folder(vehicle, gains, samples=samples, scenario=scenario,
                                   seed=seed, scheduler=scheduler, workers=workers,
                                   out=out_dir, margins=margins, progress=progress)
        if as_json:
            _emit_json(cert)
            return
        _show(check_section(cert))
        if cert["worst"]:
            w = cert["worst"][0]
            g = f" --gains {gains}" if gains is not None else ""
            out.print(f"replay the worst: rotortune sim {vehicle} --scenario {scenario}{g} "
                      f"--sample {out_dir / w['sample_file']}", highlight=False)
        out.print(f"certificate: {out_dir / 'check.json'}, samples: "
                  f"{out_dir / 'samples.csv'}, figure: {out_dir / 'histograms.png'}",
                  highlight=False)

    _run(body)


@app.command("sweep")
def sweep_cmd(
    sweep_file: Path = typer.Argument(..., help="Sweep file: a base vehicle and its variants "
                                      "(docs/campaigns.md)."),
    out_dir: Path | None = typer.Option(None, "--out", help="Folder of the sweep "
                                           "[default: runs/sweep-<name>]; rerun into it to "
                                           "resume."),
    budget: int | None = typer.Option(None, min=0, max=200, help="Override the file's "
                                         "tuning budget (generations per stage)."),
    samples: int | None = typer.Option(None, min=1, help="Override the file's check "
                                          "samples."),
    scheduler: str | None = typer.Option(None, help="A running Dask scheduler for the "
                                            "checks, tcp://HOST:PORT."),
    workers: int | None = typer.Option(None, min=0, help="Local worker processes for the "
                                          "checks [default: one per core]; 0: no Dask."),
    as_json: bool = typer.Option(False, "--json", help="Print the ranking as JSON."),
) -> None:
    """Design sweep: tune (the full procedure) and check every variant of a base vehicle,
    then rank them; an interrupted sweep resumes from its last completed step.

    Examples:

      rotortune sweep propellers.yaml

      rotortune sweep propellers.yaml --budget 2 --samples 50 --json
    """
    def body():
        with _spinner("sweeping", log_steps=True) as progress:
            s = sweep_to_folder(sweep_file, out=out_dir, scheduler=scheduler,
                                workers=workers, budget=budget, samples=samples,
                                progress=progress)
        if as_json:
            _emit_json(s)
            return
        _show(sweep_section(s))
        if s["reused"]:
            out.print(f"reused from the previous run: {', '.join(s['reused'])}",
                      highlight=False)
        out.print(f"ranking: {Path(s['folder']) / 'sweep.json'}; each variant's gains: "
                  f"{s['folder']}/VARIANT/gains.yaml", highlight=False)

    _run(body)


# --------------------------------------------------------------------------------- tune
class StageChoice(StrEnum):
    axis = "axis"
    stand = "stand"
    full = "full"
    all = "all"


class Robust(StrEnum):
    cautious = "cautious"
    nominal = "nominal"


class Structure(StrEnum):
    cascade = "cascade"
    px4 = "px4"
    ardupilot = "ardupilot"


@app.command("tune")
def tune_cmd(
    vehicle: str = typer.Argument(..., help="vehicle.yaml, or a bundled name: kruk, falcon-v5."),
    stage: StageChoice = typer.Option(StageChoice.all, help="axis, stand, full or all."),
    axis: list[Axis] | None = typer.Option(None, help="Loops of the axis stage (repeat): "
                                              "roll, pitch, yaw, vertical; default all."),
    budget: int = typer.Option(8, min=0, max=200, help="Generations of the global search per "
                               "stage; 0 scores the starting gains only (manual tuning)."),
    seed: int = typer.Option(0, help="Seed of the search and of the noise."),
    robust: Robust = typer.Option(Robust.cautious, help="cautious (worst case over the "
                                  "robust set) or nominal."),
    quantile: float = typer.Option(1.0, min=0.5, max=1.0, help="Score candidates by this "
                                   "quantile of their costs over the robust set (1: worst)."),
    gains: Path | None = typer.Option(None, help="Start from these gains (a 'controller:' "
                                         "file) instead of the vehicle file's."),
    set_: list[str] | None = typer.Option(None, "--set", help="Override a starting gain, "
                                             "e.g. --set roll.rate.p=0.12, or a firmware "
                                             "parameter, --set MC_ROLLRATE_P=0.12 (repeat)."),
    structure: Structure | None = typer.Option(None, help="Controller structure to tune in: "
                                            "cascade, px4 or ardupilot [default: the vehicle "
                                            "file's]; px4/ardupilot give firmware parameters "
                                            "for rotortune export."),
    out_path: Path = typer.Option(Path("gains.yaml"), "--out", help="Gains file to write."),
    report: Path | None = typer.Option(None, help="Folder for the tuning report "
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
        with _spinner("tuning") as progress:
            s = tune_to_folder(vehicle, out=out_path, report=report, stage=stage.value,
                               loops=tuple(a.value for a in axis) if axis else (
                                   "roll", "pitch", "yaw", "vertical"),
                               budget=budget, seed=seed, robust=robust.value,
                               quantile=quantile, gains=gains, overrides=set_ or [],
                               structure=structure.value if structure else None,
                               progress=progress)
        if as_json:
            _emit_json(s)
            return
        _show(verdict_section(s, gains=s["out"]), tuning_section(s, robust=robust.value))
        out.print(f"gains: {s['out']}, report: {s['report']}/", highlight=False)

    _run(body)


# --------------------------------------------------------------------------------- demo
class FirmwareFormat(StrEnum):
    px4 = "px4"
    ardupilot = "ardupilot"


@app.command("demo")
def demo(
    vehicle: str = typer.Option("kruk", help="Bundled vehicle: kruk or falcon-v5."),
    out_dir: Path = typer.Option(Path("rotortune-demo"), "--out", help="Output folder."),
    firmware: FirmwareFormat = typer.Option(FirmwareFormat.px4, help="Flight stack to tune "
                                            "for and export to."),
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
        with _spinner("starting the demo", log_steps=True) as progress:
            result = run_demo(vehicle, out_dir, firmware=firmware.value, budget=budget,
                              progress=progress)
        if as_json:
            _emit_json(result.to_dict())
            return
        sections = demo_sections(result.to_dict())
        _show(*sections[:-1], rule=True)
        out.print()
        _show(sections[-1])

    _run(body)


# --------------------------------------------------------------------------------- init
class Source(StrEnum):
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
        made = init_project(folder, source.value)
        files = sorted(p.relative_to(made).as_posix() for p in made.rglob("*") if p.is_file())
        if as_json:
            _emit_json({"folder": str(made), "from": source.value, "files": files})
            return
        out.print(f"project folder {made}/ from {source.value}: {len(files)} files",
                  highlight=False)
        out.print(f"next: read {made / 'README.md'}, then rotortune vehicle show "
                  f"{made / 'vehicle.yaml'}", highlight=False)

    _run(body)


# ------------------------------------------------------------------------------- report
@app.command("report")
def report_cmd(
    runs: Path = typer.Argument(..., help="Folder of runs, e.g. a 'rotortune demo --out DIR' "
                                "folder or a project's runs/."),
    out_path: Path | None = typer.Option(None, "--out", help="HTML file to write "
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
                  f"{s['params']} parameter files)", highlight=False)

    _run(body)


# ------------------------------------------------------------------------------- export
@app.command("export")
def export_cmd(
    gains: Path = typer.Argument(..., help="Gains file tuned in the px4 or ardupilot structure."),
    fmt: FirmwareFormat = typer.Option(..., "--format", help="px4 (QGroundControl .params) or "
                                       "ardupilot (.param)."),
    vehicle: str | None = typer.Option(None, help="Vehicle file or bundled name; default "
                                          "the gains file's provenance.vehicle."),
    out_path: Path | None = typer.Option(None, "--out", help="File to write [default: the "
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
        result = export(gains, fmt.value, vehicle=vehicle, out=out_path, clamp=clamp)
        if as_json:
            _emit_json(result.to_dict())
        else:
            _show(export_section(result.to_dict()))

    _run(body)


@app.command("ui")
def ui_cmd(
    vehicle: str = typer.Argument(..., help="Vehicle file or bundled name (kruk, falcon-v5)."),
    gains: Path | None = typer.Option(None, help="Start from these gains (a gains file, "
                                      ".params/.param or log) [default: the vehicle file's]."),
    structure: Structure | None = typer.Option(None, help="Structure to tune in [default: "
                                               "the gains'; another starts from the "
                                               "firmware's defaults]."),
    compare: Path | None = typer.Option(None, help="Other gains (e.g. tuned ones) drawn as "
                                        "a second ghost trace."),
    scenario: str = typer.Option("roll-step", help="Builtin scenario or scenario file."),
    plant: Plant | None = typer.Option(None, help="Plant; default the scenario's, else axis."),
    duration: float = typer.Option(5.0, min=0.1, max=120.0, help="Seconds simulated."),
    out_path: Path = typer.Option(Path("gains.yaml"), "--out", help="Gains file Save writes."),
    port: int = typer.Option(8765, min=1, max=65535, help="Port on 127.0.0.1."),
    no_browser: bool = typer.Option(False, "--no-browser", help="Do not open a browser."),
) -> None:
    """Tune by hand in the browser: sliders per gain, the response redrawn on every change.

    Serves a local page (127.0.0.1 only) until Ctrl-C. Save writes the gains file (--out);
    Export writes it and the firmware parameter file beside it (px4, ardupilot).

    Examples:

      rotortune ui kruk --structure px4

      rotortune ui kruk --gains kruk-gains.yaml --scenario pitch-doublet --no-browser

      rotortune ui kruk --structure px4 --compare px4-gains.yaml
    """
    def body():
        try:  # deferred: Starlette and uvicorn, the optional ui extra
            from rotortune.ui.server import serve
        except ImportError as exc:
            _fail(f"rotortune ui needs the server's packages ({exc.name}): "
                  "pip install rotortune[ui]")

        session = Session(vehicle, gains, structure=structure.value if structure else None,
                          scenario=scenario, plant=plant.value if plant else None,
                          duration_s=duration, compare=compare)
        err.print(f"rotortune ui: http://127.0.0.1:{port}/ ({session.vehicle.name}, "
                  f"{session.structure}, {session.scenario.name}); Ctrl-C to stop",
                  highlight=False)
        serve(session, port=port, open_browser=not no_browser, gains_out=out_path)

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
        summary = params_summary(file, every=all_)
        if as_json:
            _emit_json(summary)
        else:
            _show(params_section(summary))

    _run(body)


@app.command("filters")
def filters_cmd(
    file: str = typer.Argument(..., help="vehicle.yaml, or a bundled name: kruk, falcon-v5."),
    firmware: FirmwareFormat | None = typer.Option(None, help="Whose filters: px4 (static "
                                                   "and ESC-RPM notches, IMU_GYRO_CUTOFF) or "
                                                   "ardupilot (harmonic notch, "
                                                   "INS_GYRO_FILTER) [default: the --gains' "
                                                   "structure, else px4]."),
    gains: str | None = typer.Option(None, help="PX4- or ArduPilot-structure gains to put the "
                                     "filters on (a gains file, .params or log; default the "
                                     "firmware's stock)."),
    out: Path | None = typer.Option(None, help="Write those gains with the filters set (a "
                                    "gains file for rotortune export)."),
    log: Path | None = typer.Option(None, "--log", help="A spool-up or tethered-hover "
                                    "recording (PX4 .ulg, ArduPilot .bin, CSV): its gyro "
                                    "spectrum against throttle, peaks against the predicted "
                                    "rotor harmonics."),
    columns: str | None = typer.Option(None, help="Column mapping of a CSV --log (time, "
                                       "roll_rate, pitch_rate, yaw_rate, motor_N)."),
    figure: Path | None = typer.Option(None, help="Write the --log's spectrogram with the "
                                       "predicted harmonics (PNG)."),
    as_json: bool = typer.Option(False, "--json", help="Print one JSON summary on stdout."),
) -> None:
    """Propose the gyro filters (notches and low-pass, PX4's or ArduPilot's) from the rotors'
    frequencies at hover, and show what each costs in every loop's margins, before the
    first flight.

    Examples:

      rotortune filters kruk

      rotortune filters kruk --firmware ardupilot --out ap-filters.yaml

      rotortune filters vehicle.yaml --gains px4-gains.yaml --out notched.yaml --json

      rotortune filters vehicle.yaml --log spoolup.ulg --figure spectrogram.png
    """
    def body():
        if figure is not None and log is None:
            raise InputError("--figure draws the spectrogram of a --log: give --log too",
                             field="--figure")
        v = load_vehicle(file)
        base = None if gains is None else resolve_controller(v, gains)
        summary = propose_filters(v, base, firmware.value if firmware else None)
        if out is not None:
            summary["out"] = str(write_notched_gains(summary, base, out))
        if log is not None:
            summary["vibration"] = vibration_analysis(v, log, columns, figure=figure)
        if as_json:
            _emit_json(summary)
        else:
            _show(filters_section(summary))
            if log is not None:
                _show(vibration_section(summary["vibration"]))

    _run(body)


# ------------------------------------------------------------------------------- verify
class ReplayPlant(StrEnum):
    stand = "stand"
    full = "full"


@app.command("verify")
def verify_cmd(
    vehicle: str = typer.Argument(..., help="vehicle.yaml, or a bundled name: kruk, "
                                  "falcon-v5, efrei-1dof."),
    log: list[Path] = typer.Option(..., "--log", help="The recording: PX4 .ulg, ArduPilot "
                                   ".bin or CSV; repeat to calibrate a rig on several."),
    gains: Path | None = typer.Option(None, help="Gains file the vehicle flew (a "
                                         "'controller:' section); default the log's "
                                         "parameters, else the vehicle file's."),
    plant: ReplayPlant = typer.Option(ReplayPlant.stand, help="Replay on the stand or the "
                                      "full plant."),
    axis: list[Axis] | None = typer.Option(None, help="Axis to compare (roll, pitch, yaw, "
                                              "vertical; repeat for several); default every "
                                              "replayed axis."),
    window: str | None = typer.Option(None, help="Part of the log, T0:T1 in seconds."),
    calibrate: str | None = typer.Option(None, help="Fit these to the log(s): "
                                            "noise,friction,inertia,lag (a rig: also "
                                            "thrust); writes <vehicle>.calibrated.yaml beside "
                                            "the vehicle file (into --out for a bundled one)."),
    predict: list[Path] | None = typer.Option(None, "--predict", help="After calibrating, "
                                              "predict this log with everything frozen "
                                              "(repeat); reported first."),
    open_loop: bool = typer.Option(False, "--open-loop", help="Drive the motors with the "
                                   "log's commands instead of the rig's controller."),
    set_: list[str] | None = typer.Option(None, "--set", help="Override a rig controller's "
                                          "gain: --set ki=0.002, or for one log "
                                          "--set trip.csv:ki=0.002 (repeat)."),
    columns: str | None = typer.Option(None, help="Column mapping of a CSV log."),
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

      rotortune verify efrei-1dof --log a.csv --columns "..." --calibrate friction,lag,thrust
      --predict b.csv --set b.csv:ki=0.002
    """
    def body():
        params = parse_params(calibrate)
        with err.status("replaying" + (" and calibrating" if params else "")):
            result = verify_to_folder(vehicle, log[0], out=out_dir, gains=gains,
                                      plant=plant.value,
                                      axis=tuple(a.value for a in axis or ()) or None,
                                      window=parse_window(window),
                                      calibrate=params, columns=columns, seed=seed,
                                      logs=log[1:], predict=predict or (),
                                      open_loop=open_loop, sets=set_ or ())
        d = result.to_dict()
        if as_json:
            _emit_json(d)
            return
        _show(verification_section(d))
        out.print(f"comparison: {out_dir / 'comparison.csv'}, figure: "
                  f"{out_dir / 'comparison.png'}, numbers: {out_dir / 'verify.json'}",
                  highlight=False)

    _run(body)


def main() -> None:
    """Entry point of the ``rotortune`` script; Ctrl-C anywhere is one line, exit code 130."""
    try:
        app()
    except KeyboardInterrupt:
        sys.stderr.write("interrupted\n")
        sys.exit(130)


if __name__ == "__main__":
    main()
