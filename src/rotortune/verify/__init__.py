"""Verification against recorded stand and flight logs (steps 10-11 of the method).

`verify`, `VerifyResult`                  -- the whole of ``rotortune verify``
`replay_scenario`, `Replay`, `run_replay` -- a log's setpoints and initial state, simulated
`compare`, `Comparison`, `AxisMetrics`    -- RMSE, squared error, correlation, delay, overshoot
`calibrate`, `Calibration`, `PARAMS`      -- friction, inertia, motor lag, noise fitted to a log
`replay_efrei`, `efrei_vehicle_path`      -- the EFREI 1-DOF bench and its recordings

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
from rotortune.verify.efrei import efrei_vehicle_path, replay_efrei
from rotortune.verify.replay import Replay, replay_scenario, run_replay
from rotortune.verify.session import VerifyResult, verify

__all__ = ["PARAMS", "AxisMetrics", "Calibration", "Comparison", "Replay", "VerifyResult",
           "calibrate", "compare", "efrei_vehicle_path", "replay_efrei", "replay_scenario",
           "run_replay", "verify"]
