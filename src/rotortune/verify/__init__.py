"""Verification against recorded stand and flight logs (steps 10-11 of the method).

`replay_scenario`, `Replay`, `run_replay` -- a log's setpoints and initial state, simulated
`compare`, `Comparison`                   -- RMSE, squared error, correlation, delay, overshoot
`calibrate`, `Calibration`                -- friction, inertia, motor lag, noise fitted to a log
`verify`, `VerifyResult`                  -- the whole of ``rotortune verify``
"""
