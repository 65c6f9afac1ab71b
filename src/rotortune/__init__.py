"""rotortune: pre-flight PID tuning for multirotors with heterogeneous propulsion.

What users get, by step of the method:

Bench data (step 2)
    `read_bench_file`, `ColumnMap`  -- a bench file as named SI columns
    `load_bench`, `BenchData`       -- fit-ready points from one or several files
    `estimate_noise`                -- sensor-noise standard deviations from IMU columns
    `fit_motor_lag`                 -- first-order motor/ESC rise and fall time constants
Unit models (step 3)
    `fit_unit`                      -- fit (and choose) a unit model, with its fit report
    `PolynomialModel`, `TakagiSugenoModel`, `UnitModel`
    `save_model`, `load_model`      -- JSON model files
Airframe (step 1)
    `load_vehicle`, `Vehicle`       -- a validated vehicle file with its unit models
    `summarize`                     -- max thrust, hover duties, allocation, authority
    `effectiveness_matrix`          -- the allocation matrix of the real geometry
Simulation (steps 4-8)
    `simulate`, `Trajectory`        -- one gain set on a plant: axis, stand or full
    `simulate_batch`, `BatchResult` -- many gain candidates in one compiled, parallel call
    `SimOptions`                    -- sub-steps, motor lag, battery, gyro filter, delay, noise
    `load_scenario`, `Scenario`     -- reference signals: builtins or scenario files
    `load_gains`                    -- a gains file (a ``controller:`` section)
Logs (step 10)
    `read_log`, `Log`               -- PX4 ULog, ArduPilot DataFlash or CSV as named SI streams
Tuning (steps 4-9)
    `tune`                          -- the sequential procedure over the robust set
Projects and reports
    `init_project`                  -- a project folder from a bundled vehicle or a template
    `build_report`                  -- one self-contained HTML report of a folder of runs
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
from .bench.data import BenchData, load_bench
from .bench.lag import fit_motor_lag
from .bench.noise import estimate_noise
from .bench.table import ColumnMap, read_bench_file
from .dynamics.compile import SimOptions
from .effectiveness import effectiveness_matrix, summarize
from .errors import InputError
from .logs import Log, read_log
from .propulsion.fit import fit_unit
from .propulsion.model import UnitModel
from .propulsion.model_file import load_model, save_model
from .propulsion.polynomial import PolynomialModel
from .project import init_project
from .report import build_report
from .propulsion.takagi_sugeno import TakagiSugenoModel
from .signals import Scenario, load_scenario
from .sim import BatchResult, Trajectory, load_gains, simulate, simulate_batch
from .tuning.procedure import tune
from .vehicle import Vehicle, load_vehicle

__version__ = "0.1.0"

__all__ = [
    "BatchResult", "BenchData", "ColumnMap", "InputError", "Log", "PolynomialModel", "Scenario",
    "SimOptions", "TakagiSugenoModel", "Trajectory", "UnitModel", "Vehicle",
    "build_report", "effectiveness_matrix", "estimate_noise", "fit_motor_lag", "fit_unit",
    "init_project", "load_bench", "load_gains", "load_model", "load_scenario", "load_vehicle",
    "read_bench_file", "read_log", "save_model", "simulate", "simulate_batch", "summarize", "tune",
]

