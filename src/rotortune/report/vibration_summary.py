"""A spool-up recording's vibration peaks against throttle as a `Section`: each peak with the
rotor harmonic it matches (predicted against measured) or marked unmatched.

Built from `rotortune.tuning.vibration.vibration_analysis` (the ``vibration`` part of
``rotortune filters --log ... --json``).
"""
from __future__ import annotations

from rotortune.report.summary import Column, Line, Notes, Section, Table, code, num, warn


def _rotor(p: dict) -> str:
    more = len(p.get("also") or [])
    return p["rotor"] + (f" (+{more} alike)" if more else "")


def vibration_section(v: dict) -> Section:
    """`vibration_analysis` output as a `Section`.

    Examples
    --------
    >>> v = {"vehicle": "X", "log": "spool.ulg", "gyro": "sensor_gyro_fifo", "rate_hz": 2000.0,
    ...      "throttle": "actuator_outputs", "segment_samples": 1024, "resolution_hz": 1.953,
    ...      "peak_rule": {"prominence_db": 10.0, "min_hz": 10.0, "max_hz": 950.0,
    ...                    "max_peaks": 8, "match": "m"},
    ...      "bins": [{"throttle_low": 0.5, "throttle_high": 0.55, "duration_s": 3.0,
    ...                "matched": [{"hz": 120.8, "level_db": -40.0, "prominence_db": 38.0,
    ...                             "rotor": "front upper", "harmonic": "fundamental",
    ...                             "predicted_hz": 120.7, "error_hz": 0.1, "also": []}],
    ...                "unmatched": [{"hz": 23.4, "level_db": -36.0, "prominence_db": 40.0}]}],
    ...      "notes": []}
    >>> s = vibration_section(v)
    >>> [[c.plain() for c in r] for r in s.blocks[1].rows]  # doctest: +NORMALIZE_WHITESPACE
    [['0.50-0.55', '3.0', '23.4', '40.0', 'unmatched', '-', '-'],
     ['0.50-0.55', '3.0', '120.8', '38.0', 'front upper fundamental', '120.7', '+0.1']]
    """
    rule = v["peak_rule"]
    sec = Section(f"{v['vehicle']}: vibration of the spool-up recording")
    sec.add(Line("gyro ", code(v["gyro"]), f" at {num(v['rate_hz'], '.0f')} Hz from ",
                 code(v["log"]), ", throttle from ", code(v["throttle"]),
                 f"; Welch PSD per throttle bin, segments of {v['segment_samples']} samples "
                 f"({num(v['resolution_hz'], '.2f')} Hz); peaks of at least "
                 f"{rule['prominence_db']:g} dB prominence from {rule['min_hz']:g} to "
                 f"{num(rule['max_hz'], '.0f')} Hz, matched {rule['match']}"))
    rows = []
    for b in v["bins"]:
        where = f"{b['throttle_low']:.2f}-{b['throttle_high']:.2f}"
        peaks = [(p, True) for p in b["matched"]] + [(p, False) for p in b["unmatched"]]
        for p, ok in sorted(peaks, key=lambda x: x[0]["hz"]):
            rows.append([where, num(b["duration_s"], ".1f"), num(p["hz"], ".1f"),
                         num(p["prominence_db"], ".1f"),
                         f"{_rotor(p)} {p['harmonic']}" if ok else warn("unmatched"),
                         num(p.get("predicted_hz"), ".1f"), num(p.get("error_hz"), "+.1f")])
    sec.add(Table(["throttle (duty)", Column("time [s]", True), Column("peak [Hz]", True),
                   Column("prominence [dB]", True), "rotor harmonic",
                   Column("predicted [Hz]", True), Column("measured - predicted [Hz]", True)],
                  rows, title="Peaks per throttle bin"))
    if not rows:
        sec.add(Notes(["no peak met the rule in any throttle bin"], kind="note"))
    h = v.get("hover") or {}
    if h.get("bin") is not None:
        def hz(key):
            return "/".join(f"{x:.1f}" for x in h.get(key) or []) or "none matched"

        sec.add(Line(f"at hover (duty {h['throttle']:.2f}): fundamental ",
                     hz("fundamental_hz"), " Hz measured (", hz("predicted_fundamental_hz"),
                     " predicted), blade pass ", hz("blade_pass_hz"), " Hz (",
                     hz("predicted_blade_pass_hz"), " predicted)"))
    if v.get("figure"):
        sec.add(Line("spectrogram with the predicted harmonics: ", code(v["figure"])))
    return sec.add(Notes(list(v.get("notes") or [])))


__all__ = ["vibration_section"]
