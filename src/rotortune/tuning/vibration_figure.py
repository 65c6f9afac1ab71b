"""The vibration figure of a spool-up recording: its spectrogram with the predicted rotor
harmonics over it, the throttle, and the spectrum against throttle with the peaks found.

Drawn from a `rotortune.tuning.vibration.VibrationAnalysis` without pyplot
(`rotortune.core.plotting.new_figure`); the caller writes it (`write_figure_atomic`).

Examples
--------
Four seconds of a 120 Hz vibration at half throttle on every motor of falcon-v5:

>>> from pathlib import Path
>>> from rotortune.airframe.vehicle import load_vehicle
>>> from rotortune.logs.vibration import Throttle, VibrationLog, blocks_from_samples
>>> from rotortune.tuning.vibration import analyse_vibration
>>> t = np.arange(4000) / 1000.0
>>> gyro = np.outer(0.01 * np.sin(2 * np.pi * 120.0 * t), [1.0, 0.5, 0.2])
>>> throttle = Throttle(t[::10], np.full((400, 8), 0.5), "duty", "example", tuple(range(8)))
>>> log = VibrationLog(Path("spool.csv"), "csv", "table", tuple(blocks_from_samples(t, gyro)),
...                    throttle)
>>> fig = vibration_figure(analyse_vibration(load_vehicle("falcon-v5"), log))
>>> [ax.get_ylabel() for ax in fig.axes][:3]
['frequency [Hz]', 'duty', 'frequency [Hz]']
"""
from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from rotortune.core.plotting import COLOURS, new_figure

if TYPE_CHECKING:
    from matplotlib.figure import Figure

#: line style of each harmonic's prediction
HARMONIC_STYLE: dict[str, dict[str, Any]] = {"fundamental": {"color": "white", "ls": "--"},
                  "blade pass": {"color": "tab:orange", "ls": "--"},
                  "2x blade pass": {"color": "tab:pink", "ls": ":"}}
OTHER_STYLE: dict[str, Any] = {"color": "white", "ls": "-."}


def _db(x: np.ndarray) -> np.ndarray:
    return 10 * np.log10(np.maximum(x, 1e-30))


def vibration_figure(res) -> Figure:
    """A `VibrationAnalysis` `res` in three panels: spectrogram (time, frequency, summed
    PSD in dB) with every rotor's predicted harmonics at each segment's duties; the mean
    duty over time; the PSD of each throttle bin with the predictions along the duty and
    the peaks (matched: circles, unmatched: red crosses)."""
    fig = new_figure((9.0, 9.0))
    gs = fig.add_gridspec(3, 1, height_ratios=[3, 1, 3], hspace=0.35)
    ax_s = fig.add_subplot(gs[0])
    ax_t = fig.add_subplot(gs[1], sharex=ax_s)
    ax_b = fig.add_subplot(gs[2])
    f = res.frequency_hz
    top = 0.5 * res.log.rate_hz
    total = _db(res.psd.sum(axis=2))  # (s, nf)
    lo, hi = np.percentile(total[:, f > 1.0], [5, 99.5]) if total.size else (0.0, 1.0)
    mesh = None
    seen: set[str] = set()
    for k in np.unique(res.segment_block):
        sel = res.segment_block == k
        t = res.segment_time_s[sel]
        if t.size == 1:
            t = np.r_[t - 0.25 * res.nperseg / res.log.rate_hz,
                      t + 0.25 * res.nperseg / res.log.rate_hz]
            z = np.repeat(total[sel], 2, axis=0)
        else:
            z = total[sel]
        mesh = ax_s.pcolormesh(t, f, z.T, shading="nearest", vmin=lo, vmax=hi,
                               cmap="viridis", rasterized=True)
        for p in res.predictions(res.duty[sel], res.voltage_v[sel]):
            style = HARMONIC_STYLE.get(p["harmonic"], OTHER_STYLE)
            label = None if p["harmonic"] in seen else f"predicted {p['harmonic']}"
            seen.add(p["harmonic"])
            ax_s.plot(res.segment_time_s[sel], p["hz"], lw=0.8, label=label, **style)
    if mesh is not None:
        fig.colorbar(mesh, ax=[ax_s, ax_t], label="gyro PSD, x+y+z [dB rad²/s²/Hz]")
    ax_s.set_ylim(0, top)
    ax_s.set_ylabel("frequency [Hz]")
    ax_s.set_title(f"{res.vehicle.name}: {res.log.source.name} ({res.log.gyro_source}, "
                   f"{res.log.rate_hz:.0f} Hz, {res.resolution_hz:.2f} Hz bins)")
    if seen:
        ax_s.legend(loc="upper left", fontsize=7, framealpha=0.6)
    for k in np.unique(res.segment_block):
        sel = res.segment_block == k
        ax_t.plot(res.segment_time_s[sel], res.throttle[sel], color=COLOURS["measured"],
                  lw=1.2, label="mean duty" if k == res.segment_block[0] else None)
    ax_t.set_xlabel("time [s]")
    ax_t.set_ylabel("duty")
    ax_t.set_ylim(0, 1)
    if res.bins:
        centres = np.array([0.5 * (b["throttle_low"] + b["throttle_high"]) for b in res.bins])
        edges = np.array([[b["throttle_low"], b["throttle_high"]] for b in res.bins])
        m = None
        for b, e in zip(res.bins, edges):  # each bin its own column: gaps stay empty
            z = _db(b["psd"].sum(axis=1))[:, None]
            m = ax_b.pcolormesh(e, np.r_[f, f[-1] + (f[1] - f[0])] - 0.5 * (f[1] - f[0]), z,
                                shading="flat", vmin=lo, vmax=hi, cmap="viridis",
                                rasterized=True)
        if m is not None:
            fig.colorbar(m, ax=ax_b, label="Welch PSD per bin [dB]")
        grid = np.linspace(edges[0, 0], edges[-1, 1], 60)
        share = res.duty / np.maximum(res.throttle[:, None], 1e-9)  # each motor's share
        spread = np.median(share, axis=0)
        v = float(np.median(res.voltage_v))
        for p in res.predictions(grid[:, None] * spread[None, :], np.full(grid.size, v)):
            style = HARMONIC_STYLE.get(p["harmonic"], OTHER_STYLE)
            ax_b.plot(grid, p["hz"], lw=0.8, **style)
        for b, c in zip(res.bins, centres):
            if b["matched"]:
                ax_b.plot([c] * len(b["matched"]), [p["hz"] for p in b["matched"]], "o",
                          mfc="none", mec="white", ms=6, label=None)
            if b["unmatched"]:
                ax_b.plot([c] * len(b["unmatched"]), [p["hz"] for p in b["unmatched"]], "x",
                          color="red", ms=7, mew=1.5)
        ax_b.set_xlim(edges[0, 0], edges[-1, 1])
    ax_b.set_ylim(0, top)
    ax_b.set_xlabel("throttle: mean duty of the motors")
    ax_b.set_ylabel("frequency [Hz]")
    ax_b.set_title("spectrum against throttle: peaks matched (o) and unmatched (x)",
                   fontsize=9)
    return fig


__all__ = ["HARMONIC_STYLE", "vibration_figure"]
