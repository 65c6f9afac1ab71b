"""The results of simulations: one run (`Trajectory`) and a batch of candidates (`BatchResult`).

Both carry named signals (SI units, body FRD / world NED); costs come from
`rotortune.sim.costs`, figures from `rotortune.sim.figures`.

Examples
--------
>>> import tempfile
>>> from rotortune.airframe.vehicle import load_vehicle
>>> from rotortune.sim.run import simulate, simulate_batch
>>> kruk = load_vehicle("kruk")
>>> tr = simulate(kruk, "roll-step", seed=0)
>>> tr.plant, tr.axes(), tr.steps, tr.stable, tr.duty.shape, tr.thrust.shape
('roll', ('roll',), 1600, True, (1600, 8), (1600, 6))
>>> ref, y = tr.response("roll")  # rad
>>> round(float(np.rad2deg(ref[-1])), 3), round(float(np.rad2deg(y[-1])), 2)
(10.0, 9.98)
>>> tr.verdict
Verdict(status='stable', reasons=())
>>> round(tr.ise("roll"), 6)
0.005047
>>> with tempfile.TemporaryDirectory() as tmp:
...     header = tr.to_csv(Path(tmp) / "roll.csv").read_text().splitlines()[0].split(",")
...     back = read_trajectory_csv(Path(tmp) / "roll.csv")
>>> header[:3], len(header)
(['time_s', 'ref_roll_rad', 'ref_pitch_rad'], 37)
>>> bool(np.allclose(back["true_roll_rad"], tr.true["roll_rad"], rtol=1e-8, atol=0))
True

A batch: the vehicle file's gains and the same with half the roll rate P.

>>> c = kruk.spec.controller
>>> rate = c.roll.rate.model_copy(update={"p": 0.5 * c.roll.rate.p})
>>> soft = c.model_copy(update={"roll": c.roll.model_copy(update={"rate": rate})})
>>> batch = simulate_batch(kruk, "roll-step", [c, soft])
>>> batch.true.shape, batch.stable.tolist()
((2, 1600, 8), [True, True])
>>> ref, ys = batch.response("roll")
>>> costs.ise(ref, ys, tr.time[1]).round(6)
array([0.005047, 0.007756])
"""
from __future__ import annotations

import csv
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import numpy as np

from rotortune.core.errors import InputError
from rotortune.core.files import atomic_path
from rotortune.core.text_table import decode_table, split_table
from rotortune.sim import costs  # noqa: F401  (the module)
from rotortune.sim.channels import CHANNELS, PLANT_AXES, REFERENCE, response_columns
from rotortune.sim.figures import trajectory_figure
from rotortune.sim.verdict import Verdict, failed, verdict


@dataclass(frozen=True)
class Trajectory:
    """One simulation run with named signals (SI units, body FRD / world NED).

    Attributes
    ----------
    time : (n,) s, k * dt
    reference : dict name -> (n,)   roll/pitch/yaw [rad], altitude [m, up]
    measured, true : dict name -> (n,)  see `CHANNELS`; measured is what the controller saw
    duty : (n, motors) commanded duty of every motor
    thrust : (n, units) thrust of every unit (N)
    voltage : (n,) V
    saturated : (n,) bool, the mixer could not meet the demand
    stable : bool; False when the run diverged and stopped early (arrays end there); whether
        it also settles and tracks is `verdict`
    plant, axis, seed, vehicle, scenario : what was run
    """

    time: np.ndarray
    reference: dict
    measured: dict
    true: dict
    duty: np.ndarray
    thrust: np.ndarray
    voltage: np.ndarray
    saturated: np.ndarray
    stable: bool
    plant: str
    seed: int
    vehicle: str
    scenario: str
    unit_names: tuple
    effort: float
    command_noise: float
    notes: tuple = ()
    inner_only: bool = False
    planned_steps: int = 0  # steps the run was to take (0: as recorded)

    @property
    def steps(self) -> int:
        return len(self.time)

    def response(self, axis: str) -> tuple[np.ndarray, np.ndarray]:
        """(reference, true response) of one axis: roll, pitch, yaw or vertical; with
        `inner_only` the rate (or climb rate, up) its inner loop tracks."""
        ref_col, out_col, sign = response_columns(axis, self.inner_only)
        return self.reference[REFERENCE[ref_col]], sign * self.true[CHANNELS[out_col]]

    def ise(self, axis: str) -> float:
        """Integral of the squared tracking error of one axis (rad²·s or m²·s); infinite
        for a run that diverged (`rotortune.sim.costs.ise`)."""
        ref, y = self.response(axis)
        n = max(self.planned_steps, self.steps)
        r_full, y_full = np.zeros(n), np.zeros(n)
        r_full[: self.steps], y_full[: self.steps] = ref, y
        dt = self.time[1] - self.time[0] if len(self.time) > 1 else 0.0
        return float(costs.ise(r_full, y_full, dt, [self.steps])[0])

    def axes(self) -> tuple[str, ...]:
        """The axes this plant moves."""
        return PLANT_AXES[self.plant]

    @cached_property
    def verdict(self) -> Verdict:
        """Whether the run flies (`rotortune.sim.verdict`): stable, diverged, oscillating or
        not tracking, with the reasons. `stable` only says the kernel did not stop it."""
        n = max(self.planned_steps, self.steps)
        true = np.zeros((n, len(CHANNELS)))
        reference = np.zeros((n, len(REFERENCE)))
        true[: self.steps] = np.column_stack([self.true[c] for c in CHANNELS])
        reference[: self.steps] = np.column_stack([self.reference[c] for c in REFERENCE])
        dt = self.time[1] - self.time[0] if len(self.time) > 1 else 1.0
        return verdict(true, reference, dt, self.axes(),
                       steps=self.steps if self.stable else min(self.steps, n - 1),
                       saturated_steps=int(np.count_nonzero(self.saturated)),
                       inner_only=self.inner_only)

    def columns(self) -> dict[str, np.ndarray]:
        """Every signal by the name of its CSV column (`to_csv`; the names carry units)."""
        cols = {"time_s": self.time}
        cols.update({f"ref_{k}": v for k, v in self.reference.items()})
        cols.update({f"meas_{k}": v for k, v in self.measured.items()})
        cols.update({f"true_{k}": v for k, v in self.true.items()})
        cols.update({f"duty_{m}": self.duty[:, m] for m in range(self.duty.shape[1])})
        cols.update({f"thrust_{u}_n": self.thrust[:, j] for j, u in enumerate(self.unit_names)})
        cols["voltage_v"] = self.voltage
        cols["saturated"] = self.saturated.astype(int)
        return cols

    def to_csv(self, path: str | Path) -> Path:
        """Write every signal as a CSV column (atomically); the header names carry units
        (`columns`; `read_trajectory_csv` reads it back)."""
        cols = self.columns()
        with atomic_path(path) as tmp, open(tmp, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(cols)
            for row in zip(*cols.values()):
                w.writerow([f"{v:.9g}" for v in row])
        return Path(path)

    def plot(self, path: str | Path | None = None, axes: Sequence[str] | None = None):
        """Reference against response per axis, squared error below; save if `path`."""

        return trajectory_figure(self, path, axes)




def read_trajectory_csv(path: str | Path) -> dict[str, np.ndarray]:
    """The columns of a trajectory CSV (`Trajectory.to_csv`) by name, as float arrays.

    Read as the other text tables are (`rotortune.core.text_table`). Raises `InputError`
    naming the file and line of a row that is not all numbers or a header without
    ``time_s``."""
    path = Path(path)
    try:
        text = decode_table(path, [], "a rotortune trajectory CSV")
    except OSError as exc:
        raise InputError(f"not readable: {exc}", file=path) from None
    line, header, rows, _ = split_table(path, text, ",", [])
    if header is None or "time_s" not in header:
        raise InputError("not a rotortune trajectory CSV: expected a header starting "
                         "time_s,ref_roll_rad,...", file=path, line=line)
    values = np.empty((len(rows), len(header)))
    for i, (n, row) in enumerate(rows):
        try:
            if len(row) != len(header):
                raise ValueError
            values[i] = [float(x) for x in row]
        except ValueError:
            raise InputError(f"expected {len(header)} numbers", file=path, line=n) from None
    return {name: values[:, j] for j, name in enumerate(header)}


@dataclass(frozen=True)
class BatchResult:
    """Many candidates on one scenario: true responses and per-candidate summaries.

    Attributes
    ----------
    time : (n,) ; reference : (n, 4) roll, pitch, yaw [rad], altitude [m up]
    true : (candidates, n, 8) true outputs (`CHANNELS`); rows after `steps` are zero
    steps : (candidates,) steps run; stable : (candidates,) bool
    effort, command_noise : (candidates,) sum of duty² and of squared duty changes
    saturated_steps : (candidates,)
    """

    time: np.ndarray
    reference: np.ndarray
    true: np.ndarray
    steps: np.ndarray
    stable: np.ndarray
    effort: np.ndarray
    command_noise: np.ndarray
    saturated_steps: np.ndarray
    plant: str
    inner_only: bool = False

    def response(self, axis: str) -> tuple[np.ndarray, np.ndarray]:
        """(reference (n,), true responses (candidates, n)) of one axis; with `inner_only`
        the rate (or climb rate) the inner loop tracks."""
        ref_col, out_col, sign = response_columns(axis, self.inner_only)
        return self.reference[:, ref_col], sign * self.true[:, :, out_col]

    def failed(self) -> np.ndarray:
        """(candidates,) bool: the runs whose `Trajectory.verdict` would not be stable
        (diverged, oscillating, not tracking; `rotortune.sim.verdict.failed`)."""
        dt = self.time[1] - self.time[0] if len(self.time) > 1 else 1.0
        return failed(self.true, self.reference, dt, PLANT_AXES[self.plant],
                      steps=np.where(self.stable, self.steps, 0),
                      saturated_steps=self.saturated_steps, inner_only=self.inner_only)


