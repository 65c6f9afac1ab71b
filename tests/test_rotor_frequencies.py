"""The rotors' frequencies at hover (what the gyro filters must keep out of the loops),
against the synthetic bench's own physics: the motor-propeller model that generated Kruk's
and Falcon V5's bench files turns at a speed the fit never saw as a formula."""
from __future__ import annotations

import math

import numpy as np
import pytest

from rotortune.airframe.effectiveness import summarize
from rotortune.airframe.vehicle import bundled_vehicle_path, load_vehicle
from rotortune.pipeline.reference import reference_spec, unit_motors
from rotortune.report.vehicle_summary import vehicle_section


@pytest.mark.parametrize("name", ["kruk", "falcon-v5"])
def test_hover_rotor_frequency_is_the_bench_motors_speed(name):
    v = load_vehicle(name)
    d = summarize(v).to_dict()
    spec = reference_spec(name)
    for battery in ("battery_full", "battery_empty"):
        point = d[battery]
        for u, got in zip(v.units, point["units"]):
            truth = unit_motors(spec, u.kind)[0]  # every motor of a unit is the same motor
            want = [float(truth.speed(duty, point["voltage_v"])) / (2 * math.pi)
                    for duty in got["hover_duty"]]
            assert got["hover_rotor_hz"] == pytest.approx(want, rel=0.005), (u.name, battery)
            assert got["blade_pass_hz"] == pytest.approx([2 * f for f in got["hover_rotor_hz"]])
    # Kruk's 15-inch rotors hover near 100 Hz; what vehicle show prints
    if name == "kruk":
        hz = [f for u in d["battery_full"]["units"] for f in u["hover_rotor_hz"]]
        assert 95 < min(hz) < max(hz) < 110
        table = vehicle_section(d).blocks[3]
        assert [c.plain() for c in table.rows[1]][-2:] == ["105", "211"]


def test_blades_and_a_rotor_without_a_speed(tmp_path):
    from cases import bundled_copy

    src = bundled_vehicle_path("kruk")
    path = bundled_copy("kruk", tmp_path / "three-blades.yaml",
                        lambda u: u.update(rotor={"inertia_kg_m2": 3.7e-4, "blades": 3}))
    units = summarize(load_vehicle(path)).to_dict()["battery_full"]["units"]
    assert np.allclose(units[1]["blade_pass_hz"], [3 * units[1]["hover_rotor_hz"][0]])
    # a model with no speed fit and no kv: no frequency, said as "-"
    import json

    model = json.loads((src.parent / "models" / "single.json").read_text(encoding="utf-8"))
    del model["report"]["rotor_speed"]
    (tmp_path / "bare.json").write_text(json.dumps(model), encoding="utf-8")

    def bare(u):
        u.pop("rotor")
        if u["kind"] == "single":
            u["model"] = str(tmp_path / "bare.json")

    path = bundled_copy("kruk", tmp_path / "bare.yaml", bare)
    d = summarize(load_vehicle(path)).to_dict()
    single = d["battery_full"]["units"][1]
    assert single["hover_rotor_hz"] is None and single["blade_pass_hz"] is None
    assert [c.plain() for c in vehicle_section(d).blocks[3].rows[1]][-2:] == ["-", "-"]
