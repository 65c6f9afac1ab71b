"""Summaries as the commands write them, with what is easy to get wrong in each."""
from __future__ import annotations

import copy

import pytest

TUNING = {
    "stages": [{"name": "roll.rate", "scenario": "roll-rate-step",
                "parameters": {"MC_ROLLRATE_P": 0.1512, "MC_ROLLRATE_D": 0.003},
                "cost_start": 1.2345, "cost": 0.56789, "ise_start": {"roll": 0.012346},
                "ise": {"roll": None}, "stable_everywhere": False,
                "unstable_on": ["inertia x1.3"]}],
    "loops": {"roll": {"margins": {
        "inner": {"gain_margin_db": None, "phase_margin_deg": 61.23, "delay_margin_s": 0.01234,
                  "crossover_hz": 7.891, "ok": True},
        "outer": {"gain_margin_db": 4.56, "phase_margin_deg": 38.1, "delay_margin_s": 0.2,
                  "crossover_hz": None, "ok": False}}},
        "pitch": {"margins": None}},
    "robust_set": [{"name": "nominal"}, {"name": "inertia x1.3"}],
    "notes": ["the yaw loop kept its gains [1 of 2]"], "wall_s": 12.345}

VERIFY = {"vehicle": "Kruk", "log": "/logs/stand-pitch.csv", "plant": "stand", "axes": ["pitch"],
          "comparison": {"stable": True, "steps": 1500, "samples": 1502, "axes": {"pitch": {
              "rmse": 0.0123, "unit": "rad", "rmse_deg": 0.70473, "correlation": 0.98765,
              "delay_s": 0.0204, "overshoot_real": 0.123, "overshoot_simulated": None}}},
          "calibration": {"params": ["friction"], "values": {"friction_scale": 1.3456789},
                          "nominal": {"friction_scale": 1.0}, "wall_s": 3.21, "evaluations": 42,
                          "before": {"pitch": {"unit": "rad", "rmse_deg": 0.9}},
                          "after": {"pitch": {"unit": "rad", "rmse_deg": 0.31}},
                          "vehicle_file": "kruk.calibrated.yaml", "notes": []},
          "notes": ["window 0..30 s"]}


@pytest.fixture
def tuning_summary() -> dict:
    """A ``tuning.json``: an infinite margin, an unstable ISE, a failed loop, a note."""
    return copy.deepcopy(TUNING)


@pytest.fixture
def verify_summary() -> dict:
    """A calibrated ``verify.json`` with a missing overshoot."""
    return copy.deepcopy(VERIFY)
