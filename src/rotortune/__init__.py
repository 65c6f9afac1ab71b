"""rotortune: pre-flight PID tuning for multirotors with heterogeneous propulsion.

What users get, by step of the method (each name is imported on first use, so
``import rotortune`` itself loads nothing heavy):

Bench data (step 2)
    `read_bench_file`, `ColumnMap`  -- a bench file as named SI columns
    `load_bench`, `BenchData`       -- fit-ready points from one or several files
    `estimate_noise`                -- sensor-noise standard deviations from IMU columns
    `fit_motor_lag`                 -- first-order motor/ESC rise and fall time constants
Unit models (step 3)
    `fit_unit`                      -- fit (and choose) a unit model, with its fit report
    `PolynomialModel`, `TakagiSugenoModel`, `UnitModel`
    `save_model`, `load_model`      -- JSON model files
    `duty_for_thrust`               -- the inverse model
Airframe (step 1)
    `load_vehicle`, `Vehicle`       -- a validated vehicle file with its unit models
    `summarize`                     -- max thrust, hover duties, allocation, authority
    `effectiveness_matrix`          -- the allocation matrix of the real geometry
Controllers and gains (step 5)
    `Controller`                    -- the one typed form of gains (cascade loops or firmware
                                       parameters)
    `load_gains`                    -- a gains file, a PX4/ArduPilot parameter file or a log's
                                       parameters, as a `Controller`
Simulation (steps 4-8)
    `simulate`, `Trajectory`        -- one gain set on a plant: axis, stand or full
    `simulate_batch`, `BatchResult` -- many controllers in one compiled, parallel call
    `SimOptions`                    -- sub-steps, motor lag, battery, gyro filter, delay, noise
    `load_scenario`, `Scenario`     -- reference signals: builtins or scenario files
Tuning (steps 4-9)
    `tune`                          -- the sequential procedure over the robust set
    `propose_filters`               -- gyro notches and low-pass from the rotors' frequencies,
                                       with what each costs in margins
Logs and verification (steps 10-11)
    `read_log`, `Log`               -- PX4 ULog, ArduPilot DataFlash or CSV as named SI streams
    `verify`                        -- replay a log, compare, optionally calibrate
    `calibrate`                     -- friction, inertia, motor lag and noise fitted to a log
Campaigns
    `Campaign`, `fly`               -- gains on many drawn plants, chunked on any executor
    `certificate`                   -- the stable fraction with its 95 % lower bound, margins,
                                       tracking quantiles and the worst samples
    `dask_executor`                 -- a Dask local cluster (or a running scheduler) to fly on
    `sweep_to_folder`               -- design variants each tuned, checked and ranked
Export, projects and reports
    `export`                        -- a gains file as a PX4 .params / ArduPilot .param file
    `init_project`                  -- a project folder from a bundled vehicle or a template
    `build_report`                  -- one self-contained HTML report of a folder of runs
    `run_demo`                      -- the whole method on a bundled reference vehicle
Errors
    `InputError`                    -- a problem with the user's input, located

Examples
--------
>>> import rotortune as rt
>>> kruk = rt.load_vehicle("kruk")
>>> round(rt.summarize(kruk).full.thrust_to_weight, 1)
2.3
>>> rt.simulate(kruk, "roll-step", seed=0).stable
True
"""
from __future__ import annotations

from importlib import import_module
from typing import TYPE_CHECKING, Any

from rotortune._version import __version__

#: public name -> the module that defines it (the catalogue above)
_API = {
    "BenchData": "rotortune.bench.data", "load_bench": "rotortune.bench.data",
    "fit_motor_lag": "rotortune.bench.lag", "estimate_noise": "rotortune.bench.noise",
    "ColumnMap": "rotortune.bench.table", "read_bench_file": "rotortune.bench.table",
    "fit_unit": "rotortune.propulsion.fit", "UnitModel": "rotortune.propulsion.model",
    "PolynomialModel": "rotortune.propulsion.polynomial",
    "TakagiSugenoModel": "rotortune.propulsion.takagi_sugeno",
    "load_model": "rotortune.propulsion.model_file",
    "save_model": "rotortune.propulsion.model_file",
    "duty_for_thrust": "rotortune.propulsion.inverse",
    "Vehicle": "rotortune.airframe.vehicle", "load_vehicle": "rotortune.airframe.vehicle",
    "Controller": "rotortune.airframe.vehicle",
    "effectiveness_matrix": "rotortune.airframe.effectiveness",
    "summarize": "rotortune.airframe.effectiveness",
    "load_gains": "rotortune.control.gains",
    "SimOptions": "rotortune.dynamics.compile",
    "simulate": "rotortune.sim.run", "simulate_batch": "rotortune.sim.run",
    "Trajectory": "rotortune.sim.trajectory", "BatchResult": "rotortune.sim.trajectory",
    "Scenario": "rotortune.sim.signals", "load_scenario": "rotortune.sim.signals",
    "tune": "rotortune.tuning.procedure", "propose_filters": "rotortune.tuning.filters",
    "Campaign": "rotortune.campaign.check", "fly": "rotortune.campaign.check",
    "certificate": "rotortune.campaign.certificate",
    "dask_executor": "rotortune.campaign.cluster",
    "sweep_to_folder": "rotortune.pipeline.sweep",
    "Log": "rotortune.logs", "read_log": "rotortune.logs",
    "verify": "rotortune.verify.session", "calibrate": "rotortune.verify.calibrate",
    "export": "rotortune.export",
    "init_project": "rotortune.pipeline.project", "build_report": "rotortune.report.html",
    "run_demo": "rotortune.pipeline.demo",
    "InputError": "rotortune.core.errors",
}

__all__ = sorted(_API) + ["__version__"]


def __getattr__(name: str) -> Any:
    """Import a public name's module on first use (PEP 562)."""
    module = _API.get(name)
    if module is None:
        raise AttributeError(f"module 'rotortune' has no attribute {name!r}")
    value = getattr(import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_API))


if TYPE_CHECKING:  # the names as type checkers and editors should see them
    from rotortune.airframe.effectiveness import effectiveness_matrix, summarize
    from rotortune.airframe.vehicle import Controller, Vehicle, load_vehicle
    from rotortune.bench.data import BenchData, load_bench
    from rotortune.bench.lag import fit_motor_lag
    from rotortune.bench.noise import estimate_noise
    from rotortune.bench.table import ColumnMap, read_bench_file
    from rotortune.campaign.certificate import certificate
    from rotortune.campaign.check import Campaign, fly
    from rotortune.campaign.cluster import dask_executor
    from rotortune.control.gains import load_gains
    from rotortune.core.errors import InputError
    from rotortune.dynamics.compile import SimOptions
    from rotortune.export import export
    from rotortune.logs import Log, read_log
    from rotortune.pipeline.demo import run_demo
    from rotortune.pipeline.project import init_project
    from rotortune.pipeline.sweep import sweep_to_folder
    from rotortune.propulsion.fit import fit_unit
    from rotortune.propulsion.inverse import duty_for_thrust
    from rotortune.propulsion.model import UnitModel
    from rotortune.propulsion.model_file import load_model, save_model
    from rotortune.propulsion.polynomial import PolynomialModel
    from rotortune.propulsion.takagi_sugeno import TakagiSugenoModel
    from rotortune.report.html import build_report
    from rotortune.sim.run import simulate, simulate_batch
    from rotortune.sim.signals import Scenario, load_scenario
    from rotortune.sim.trajectory import BatchResult, Trajectory
    from rotortune.tuning.filters import propose_filters
    from rotortune.tuning.procedure import tune
    from rotortune.verify.calibrate import calibrate
    from rotortune.verify.session import verify
