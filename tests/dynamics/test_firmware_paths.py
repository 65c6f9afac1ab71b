"""The kernel's firmware output paths against their references, bit for bit.

The kernel writes PX4's allocation and ArduPilot's mixer out in its loop; `px4.allocate` and
`ardupilot.mix` are the tested references (tests/control/test_structures.py). With the rate
loops reduced to feed-forward (P, I, D 0, FF 1) and the inner loops driven directly, the
kernel's torque demand is the reference's rate column, so every step's duties can be
computed from the references in Python: they must be the same numbers (to the last bit of
ArduPilot's `actuator_for_thrust` and PX4's `output_duty`, the output range from idle, which
LLVM may contract into fused multiply-adds once they are inlined into the fastmath kernel;
the mixers themselves are exact).
"""
from __future__ import annotations

import numpy as np
import pytest

from rotortune.airframe.vehicle import Controller, load_vehicle
from rotortune.control import ardupilot, px4
from rotortune.control.layout import (
    F0,
    F_BAT_MAX,
    F_CURVE,
    F_FLTT,
    F_HOVER,
    F_SPIN_MAX,
    F_SPIN_MIN,
    F_THR_MAX,
    F_THR_MIN,
    F_THR_MIX,
    F_YAW_HEADROOM,
    G_D,
    G_FF,
    G_I,
    G_OLIM,
    G_OUTER,
    G_P,
    N_GAIN,
    NO_LIMIT,
)
from rotortune.dynamics.compile import SimOptions, compile_vehicle, gains_vector, options_vector
from rotortune.dynamics.kernel import N_CHANNELS, N_NOISE, run
from rotortune.sim.run import plant_arrays

RATE = 400.0
N = 400
AXES = {"roll": 0, "pitch": 1, "yaw": 2}


@pytest.fixture(scope="module")
def kruk():
    v = load_vehicle("kruk")
    return v, compile_vehicle(v)


def feed_forward_gains(vehicle, structure: str) -> np.ndarray:
    """The structure's derived defaults with every loop reduced to FF 1 (no limit), and
    nothing that rounds between the setpoint and the mixer: no ArduPilot target filter,
    battery compensation or MOT_THR_MIX_MAX."""
    g = gains_vector(Controller(structure=structure), vehicle)
    for lp in range(4):
        b = lp * N_GAIN
        g[b + G_OUTER] = g[b + G_P] = g[b + G_I] = g[b + G_D] = 0.0
        g[b + G_FF], g[b + G_OLIM] = 1.0, NO_LIMIT
        g[F0 + F_FLTT + lp] = 0.0
    g[F0 + F_BAT_MAX] = 0.0
    g[F0 + F_THR_MIX] = 0.0
    return g


def kernel_duties(cv, plant, g, reference):
    options = options_vector(cv, plant, RATE, N / RATE,
                             SimOptions(noise=False, motor_lag=False, inner_only=True,
                                        angle_limit_rad=1e3, rate_limit_rad_s=1e6), None)
    n = reference.shape[0]
    duty = np.zeros((n, cv.n_motors))
    steps, *_ = run(plant_arrays(cv), g, options, reference, np.zeros((n, N_NOISE)),
                    np.zeros(N_NOISE), np.array([1.0, 0, 0, 0, 0, 0, 0, 0, 0]),
                    np.zeros((0, cv.n_motors)), np.zeros((n, N_CHANNELS)),
                    np.zeros((n, N_CHANNELS)), duty, np.zeros((n, cv.n_units)), np.zeros(n),
                    np.zeros(n, dtype=np.int8))
    assert steps == n
    return duty


@pytest.mark.parametrize("plant", list(AXES))
@pytest.mark.parametrize("structure", ["px4", "ardupilot"])
def test_the_kernels_mixer_is_the_reference(kruk, structure, plant):
    vehicle, cv = kruk
    g = feed_forward_gains(vehicle, structure)
    fw = g[F0:]
    axis = AXES[plant]
    reference = np.zeros((N, 4))
    # rate setpoints = normalised torque demands, far into saturation and back
    reference[:, axis] = np.random.default_rng(axis).uniform(-2.0, 2.0, N)
    got = kernel_duties(cv, plant, g, reference)
    want = np.zeros_like(got)
    out, flags = np.zeros(cv.n_motors), np.zeros(4)
    target = 0.0
    for k in range(N):
        demand = np.zeros(3)
        if structure == "px4":
            demand[axis] = reference[k, axis]
            collective = max(min(-fw[F_HOVER], -fw[F_THR_MIN]), -fw[F_THR_MAX])
            px4.allocate(cv.px4_mix, cv.px4_alloc, np.array([*demand, collective]), out, flags)
            duty = [px4.output_duty(px4.command_for_thrust(u, fw[F_CURVE]), idle)
                    for u, idle in zip(out, cv.idle_duty)]
        else:
            # AC_PID's target filter at 1 (no cutoff): y + 1 (x - y), as the kernel rounds it
            sp = reference[k, axis]
            target = sp if k == 0 else target + (sp - target)
            demand[axis] = target
            hover = fw[F_HOVER]
            ardupilot.mix(cv.ap_factors, *demand, hover, hover,
                          1.0 / ardupilot.lift_max(fw[F_CURVE], 1.0), fw[F_YAW_HEADROOM], out,
                          flags)
            duty = [ardupilot.actuator_for_thrust(t, fw[F_CURVE], 1.0, fw[F_SPIN_MIN],
                                                  fw[F_SPIN_MAX]) for t in out]
        want[k] = np.clip(duty, 0.0, 1.0)
    # to the last bit but for the contracted output curves (a fresh compile contracts them,
    # seen: 2.2e-16 on 15 % of PX4's duties)
    np.testing.assert_allclose(got, want, rtol=0, atol=4e-16)
    if structure == "px4":
        assert np.all(got >= cv.idle_duty)  # every output's range starts at its idle
    assert np.ptp(got) > 0.3  # the demands really moved (and saturated) the motors
