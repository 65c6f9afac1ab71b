"""The ESC start threshold of every motor: the lowest duty at which the bench saw it turn.

Below its start threshold an ESC keeps the rotor stopped; a flight controller must never
command less in flight (its idle, spin-min, sits above it). `start_duty` reads it from the
bench points of a unit: each motor's sweep with the unit's other motor off, the rotor counted
as turning where the speed sensor reads clearly above zero, or, for a rotor the sensor does
not see, where the thrust rises clearly above the zero-signal reading.

Examples
--------
>>> from rotortune.bench.data import load_bench
>>> from rotortune.pipeline.reference import reference_folder
>>> bench = reference_folder("kruk") / "bench"
>>> start_duty(load_bench(sorted(bench.glob("single_*.csv"))))
StartDuty(duty=(0.1,), evidence=('rpm',))
>>> start_duty(load_bench(sorted(bench.glob("coaxial_*.csv"))))  # the sensor sees the upper
StartDuty(duty=(0.125, 0.25), evidence=('rpm', 'thrust'))
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rotortune.bench.data import BenchData

#: a rotor turns where its speed exceeds this share of the sweep's highest speed
RPM_SHARE = 0.01
#: without a speed reading: where the thrust exceeds the zero-signal reading by this share
#: of the sweep's largest thrust (well above a load cell's noise, well below hover)
THRUST_SHARE = 0.02
RULE = (f"lowest bench duty of each motor (the unit's other motor off) from which on the "
        f"rotor turns at every battery voltage: speed above {RPM_SHARE:.0%} of the sweep's "
        f"highest where the speed sensor sees that rotor, else thrust above the zero-signal "
        f"reading by {THRUST_SHARE:.0%} of the sweep's largest")


@dataclass(frozen=True)
class StartDuty:
    """The start threshold of each motor of a unit (single: one; coaxial: upper, lower).

    Attributes
    ----------
    duty : tuple of float or None
        The lowest duty from which on the bench saw the rotor turn, at every voltage level;
        None where no sweep of that motor shows it (no rows with it alone, or it never ran).
    evidence : tuple of str
        ``"rpm"`` (the speed sensor), ``"thrust"`` (the load cell) or ``"none"``, per motor.
    """

    duty: tuple[float | None, ...]
    evidence: tuple[str, ...]

    def to_dict(self) -> dict:
        """The fit report's ``esc_start`` entry."""
        return {"duty": list(self.duty), "evidence": list(self.evidence), "rule": RULE}


def _sweep_rows(data: BenchData, m: int) -> np.ndarray:
    """Rows of motor m's own sweep: every other motor off; a coaxial bench that never runs
    one rotor alone gives its equal-duty rows instead (both rotors then start together)."""
    others = [k for k in range(data.n_motors) if k != m]
    alone = np.all(data.duty[:, others] <= 1e-9, axis=1) if others else \
        np.ones(len(data), dtype=bool)
    if len(np.unique(np.round(data.duty[alone, m], 9))) >= 2:
        return alone
    return np.all(np.abs(data.duty - data.duty[:, :1]) <= 1e-9, axis=1)


def _lowest_running(duty: np.ndarray, running: np.ndarray) -> float | None:
    """The lowest duty from which every row of the sweep runs (None: none runs)."""
    moving = running & (duty > 1e-9)
    if not moving.any():
        return None
    stopped = duty[~moving]
    above = duty[moving] > (stopped.max() if len(stopped) else -1.0)
    return float(duty[moving][above].min()) if above.any() else None


def start_duty(data: BenchData) -> StartDuty:
    """The ESC start threshold of every motor of the unit `data` was recorded from.

    Each motor's sweep (the other motor off) is read per file; the threshold is the highest
    over the files (voltage levels), so the rotor starts at every battery voltage measured.
    The bench's step size bounds it: the true threshold lies between the last stopped step
    and the returned one.
    """
    duties, evidence = [], []
    for m in range(data.n_motors):
        rows = _sweep_rows(data, m)
        sees = data.rpm is not None and bool(np.any(data.rpm[rows & (data.duty[:, m] > 1e-9)]
                                                    > 0))
        found: list[float | None] = []
        for r in np.unique(data.run[rows]):
            sweep = rows & (data.run == r)
            duty = data.duty[sweep, m]
            if sees:
                assert data.rpm is not None
                speed = data.rpm[sweep]
                running = speed > RPM_SHARE * max(float(speed.max()), 0.0)
            else:
                zero = np.all(data.duty <= 1e-9, axis=1) & (data.run == r)
                base = float(np.mean(data.thrust_n[zero])) if zero.any() else 0.0
                rise = data.thrust_n[sweep] - base
                running = rise > THRUST_SHARE * max(float(rise.max()), 0.0)
            found.append(_lowest_running(duty, running))
        known = [d for d in found if d is not None]
        duties.append(max(known) if known else None)
        evidence.append(("rpm" if sees else "thrust") if known else "none")
    return StartDuty(tuple(duties), tuple(evidence))


__all__ = ["RULE", "StartDuty", "start_duty"]
