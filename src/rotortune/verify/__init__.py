"""Verification against recorded stand and flight logs (steps 10-11 of the method).

`verify`, `VerifyResult`                  -- the whole of ``rotortune verify``
`replay_scenario`, `Replay`, `run_replay` -- a log's setpoints and initial state, simulated
`compare`, `Comparison`, `AxisMetrics`    -- RMSE, squared error, correlation, delay, overshoot
`calibrate`, `Calibration`, `PARAMS`      -- friction, inertia, motor lag, noise fitted to a log
`rig_replay`, `RigReplay`                 -- a rig flying its own controller (pid, discrete)
`calibrate_rig`, `RigCalibration`         -- a rig fitted on one or several recordings

Examples
--------
Kruk's bundled (synthetic) stand log against a replay of it with the vehicle file's gains:

>>> import rotortune.verify as rv
>>> from rotortune.airframe.vehicle import load_vehicle
>>> from rotortune.logs import read_log
>>> from rotortune.pipeline.reference import stand_log_path
>>> kruk = load_vehicle("kruk")
>>> rp = rv.replay_scenario(read_log(*stand_log_path("kruk")), kruk)
>>> tr = rv.run_replay(kruk, rp, seed=0)
>>> c = rv.compare(rp.time, rp.setpoint, rp.measured, {"pitch": tr.true["pitch_rad"]})
>>> m = c.metrics["pitch"]
>>> round(m.rmse, 4), round(m.correlation, 3), round(m.delay_s, 3), m.samples
(0.0179, 0.994, 0.02, 3200)
>>> rv.PARAMS  # what `calibrate` can fit to make the replay match the log
('noise', 'friction', 'inertia', 'lag')
"""
from rotortune.verify.calibrate import PARAMS, Calibration, calibrate
from rotortune.verify.compare import AxisMetrics, Comparison, compare
from rotortune.verify.replay import Replay, replay_scenario, run_replay
from rotortune.verify.rig import RigReplay, rig_replay
from rotortune.verify.rig_fit import RigCalibration, calibrate_rig
from rotortune.verify.session import VerifyResult, verify

__all__ = ["PARAMS", "AxisMetrics", "Calibration", "Comparison", "Replay", "RigCalibration",
           "RigReplay", "VerifyResult", "calibrate", "calibrate_rig", "compare", "replay_scenario",
           "rig_replay", "run_replay", "verify"]
