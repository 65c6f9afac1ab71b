"""Verification against recorded stand and flight logs (steps 10-11 of the method).

`verify`, `VerifyResult`                  -- the whole of ``rotortune verify``
`replay_scenario`, `Replay`, `run_replay` -- a log's setpoints and initial state, simulated
`compare`, `Comparison`, `AxisMetrics`    -- RMSE, squared error, correlation, delay, overshoot
`calibrate`, `Calibration`, `PARAMS`      -- friction, inertia, motor lag, noise fitted to a log
`replay_efrei`, `efrei_vehicle_path`      -- the EFREI 1-DOF bench and its recordings
"""
from rotortune.verify.calibrate import PARAMS, Calibration, calibrate
from rotortune.verify.compare import AxisMetrics, Comparison, compare
from rotortune.verify.efrei import efrei_vehicle_path, replay_efrei
from rotortune.verify.replay import Replay, replay_scenario, run_replay
from rotortune.verify.session import VerifyResult, verify

__all__ = ["PARAMS", "AxisMetrics", "Calibration", "Comparison", "Replay", "VerifyResult",
           "calibrate", "compare", "efrei_vehicle_path", "replay_efrei", "replay_scenario",
           "run_replay", "verify"]
