"""Every plant's open-loop response against scipy's solve_ivp on the same continuous equations.

The reference here is written independently of the kernel: unit forces from the models'
numpy evaluation, rotation by scipy's Rotation, Euler's equation with numpy, integrated by
DOP853 at tight tolerances over each control period with the duties held.
"""
from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.spatial.transform import Rotation

from rotortune.airframe.effectiveness import operating_point
from rotortune.airframe.vehicle import load_vehicle
from rotortune.control.layout import N_GAINS
from rotortune.core.units import G0
from rotortune.dynamics.compile import SimOptions, compile_vehicle, options_vector
from rotortune.dynamics.kernel import run
from rotortune.sim.run import plant_arrays

RATE = 400.0
N = 400  # 1 s


@pytest.fixture(scope="module")
def kruk():
    v = load_vehicle("kruk")
    return v, compile_vehicle(v)


def duty_input(vehicle, cv, amplitude=0.04):
    """Hover duties of every motor plus a different sinusoid on each."""
    hover = operating_point(vehicle, vehicle.spec.battery.voltage_full_v)
    d0 = np.zeros(cv.n_motors)
    for u, h in zip(vehicle.units, hover.units):
        for m, d in zip(u.spec.motors, h.duty):
            d0[m] = d
    t = np.arange(N) / RATE
    phase = np.arange(cv.n_motors)
    return np.clip(d0 + amplitude * np.sin(2 * np.pi * (1.5 + 0.3 * phase) * t[:, None] + phase),
                   0, 1)


def unit_wrench(vehicle, duty, voltage, arms=None):
    """Body force and moment (FRD) of all units at the motors' duties, numpy evaluation."""
    f, m = np.zeros(3), np.zeros(3)
    for j, u in enumerate(vehicle.units):
        d = duty[list(u.spec.motors)]
        t = u.model.thrust(d if u.kind == "coaxial" else d[0], voltage)[0]
        q = u.model.torque(d if u.kind == "coaxial" else d[0], voltage)[0]
        r = u.arm_m if arms is None else arms[j]
        f += t * u.axis
        m += t * np.cross(r, u.axis) + u.spin_sign[0] * q * u.axis
    return f, m


def rotor_momentum(vehicle, duty, voltage):
    """The rotors' angular momentum (body FRD, N·m·s) at the motors' duties: inertia times
    the speed curve of the unit model's fit, along the rotor's angular velocity (a cw rotor,
    seen from above along its thrust axis, turns about minus that axis)."""
    h = np.zeros(3)
    for u in vehicle.units:
        for k, m in enumerate(u.spec.motors):
            c = u.rotors.speed[k]
            d = duty[m]
            w = max(c[0] + c[1] * d + c[2] * d * d + voltage * (c[3] + c[4] * d + c[5] * d * d),
                    0.0)
            h += u.rotors.inertia_kg_m2[k] * w * (-u.spin_sign[k] * u.axis)
    return h


QUIET = SimOptions(noise=False, motor_lag=False)
SUBSTEP = 1.0 / RATE / QUIET.substeps  # a duty step's rotor reaction acts over the first


def kernel_run(cv, plant, duty, state0, opts=QUIET):
    """(true outputs, final state) of an open-loop kernel run that must not diverge."""
    n = duty.shape[0]
    options = options_vector(cv, plant, RATE, n / RATE, opts, None)
    true = np.zeros((n, 8))
    empty = np.zeros((0, 0))
    steps, stable, *_, state = run(plant_arrays(cv), np.zeros(N_GAINS), options,
                                   np.zeros((n, 4)), np.zeros((n, 9)), np.zeros(9), state0, duty,
                                   empty, true, empty, empty, np.zeros(0),
                                   np.zeros(0, dtype=np.int8))
    assert steps == n and stable
    return true, state


def kernel_open_loop(vehicle, cv, plant, duty, state0, opts=QUIET):
    return kernel_run(cv, plant, duty, state0, opts)[0]


def reference_full(vehicle, duty, voltage, y0):
    inertia = vehicle.inertia
    inv = np.linalg.inv(inertia)

    def rhs(_, y, f, m, h):
        q, w = y[:4], y[4:7]
        qw, qx, qy, qz = q
        omega = np.array([[0, -w[0], -w[1], -w[2]], [w[0], 0, w[2], -w[1]],
                          [w[1], -w[2], 0, w[0]], [w[2], w[1], -w[0], 0]])
        dq = 0.5 * omega @ q
        dw = inv @ (m - np.cross(w, inertia @ w + h))  # the rotors' gyroscopic term
        rot = Rotation.from_quat([qx, qy, qz, qw]).as_matrix()
        return np.concatenate([dq, dw, [y[8], G0 + (rot @ f)[2] / vehicle.mass_kg]])

    return _piecewise(rhs, lambda d: unit_wrench(vehicle, d, voltage), duty, y0,
                      lambda d: rotor_momentum(vehicle, d, voltage))


def _piecewise(rhs, wrench, duty, y0, momentum=None):
    """Each control period with its duties held; with `momentum` (duties -> the rotors'
    angular momentum), `rhs` takes it too, and the change of momentum from the period before
    acts on the body over the period's first physics sub-step (`SUBSTEP`), as a torque
    -dh/dt."""
    out = [np.array(y0, float)]
    y = np.array(y0, float)
    h_prev = None if momentum is None else momentum(duty[0])
    for k in range(duty.shape[0] - 1):
        f, m = wrench(duty[k])
        t0, t1 = k / RATE, (k + 1) / RATE
        if momentum is None:
            y = solve_ivp(rhs, (t0, t1), y, args=(f, m), method="DOP853", rtol=1e-11,
                          atol=1e-12).y[:, -1]
        else:
            h = momentum(duty[k])
            kick = -(h - h_prev) / SUBSTEP
            h_prev = h
            y = solve_ivp(rhs, (t0, t0 + SUBSTEP), y, args=(f, m + kick, h), method="DOP853",
                          rtol=1e-11, atol=1e-12).y[:, -1]
            y = solve_ivp(rhs, (t0 + SUBSTEP, t1), y, args=(f, m, h), method="DOP853",
                          rtol=1e-11, atol=1e-12).y[:, -1]
        out.append(y)
    return np.array(out)


def euler_of(q):
    r = Rotation.from_quat(np.column_stack([q[:, 1], q[:, 2], q[:, 3], q[:, 0]]))
    yaw, pitch, roll = r.as_euler("ZYX").T
    return roll, pitch, yaw


def test_full_plant_matches_solve_ivp(kruk):
    vehicle, cv = kruk
    duty = duty_input(vehicle, cv)
    s0 = np.array([1, 0, 0, 0, 0.2, -0.1, 0.3, -2.0, 0.0])
    s0[:4] = Rotation.from_euler("ZYX", [0.1, 0.05, -0.08]).as_quat()[[3, 0, 1, 2]]
    got = kernel_open_loop(vehicle, cv, "full", duty, s0)
    ref = reference_full(vehicle, duty, vehicle.spec.battery.voltage_full_v, s0)
    roll, pitch, yaw = euler_of(ref[:, :4])
    np.testing.assert_allclose(got[:, 0], roll, atol=1e-7)
    np.testing.assert_allclose(got[:, 1], pitch, atol=1e-7)
    np.testing.assert_allclose(got[:, 2], yaw, atol=1e-7)
    np.testing.assert_allclose(got[:, 3:6], ref[:, 4:7], atol=1e-6)
    np.testing.assert_allclose(got[:, 6], -ref[:, 7], atol=1e-7)
    np.testing.assert_allclose(got[:, 7], ref[:, 8], atol=1e-7)
    assert np.ptp(got[:, 0]) > 0.05  # the input really moved the vehicle


@pytest.mark.parametrize("plant, axis", [("roll", 0), ("pitch", 1), ("yaw", 2)])
def test_axis_plants_match_solve_ivp(kruk, plant, axis):
    vehicle, cv = kruk
    duty = duty_input(vehicle, cv)
    inertia = vehicle.inertia[axis, axis]

    def rhs(_, y, f, m, h):  # about one body axis the rotors' gyroscopic term has no part
        return [y[1], m[axis] / inertia]

    v_full = vehicle.spec.battery.voltage_full_v
    ref = _piecewise(rhs, lambda d: unit_wrench(vehicle, d, v_full), duty, [0.0, 0.0],
                     lambda d: rotor_momentum(vehicle, d, v_full))
    got = kernel_open_loop(vehicle, cv, plant, duty, np.array([1.0, 0, 0, 0, 0, 0, 0, 0, 0]))
    np.testing.assert_allclose(got[:, axis], ref[:, 0], atol=1e-9)
    np.testing.assert_allclose(got[:, 3 + axis], ref[:, 1], atol=1e-8)
    assert np.ptp(got[:, 3 + axis]) > 0.01


def test_vertical_plant_matches_solve_ivp(kruk):
    vehicle, cv = kruk
    duty = duty_input(vehicle, cv)

    def rhs(_, y, f, m):
        return [y[1], G0 + f[2] / vehicle.mass_kg]

    ref = _piecewise(rhs, lambda d: unit_wrench(vehicle, d, vehicle.spec.battery.voltage_full_v),
                     duty, [-1.0, 0.0])
    s0 = np.array([1.0, 0, 0, 0, 0, 0, 0, -1.0, 0])
    got = kernel_open_loop(vehicle, cv, "vertical", duty, s0)
    np.testing.assert_allclose(got[:, 6], -ref[:, 0], atol=1e-9)
    np.testing.assert_allclose(got[:, 7], ref[:, 1], atol=1e-9)


def test_stand_plant_matches_solve_ivp(kruk):
    vehicle, cv = kruk
    st = vehicle.spec.stand  # pitch stand, pivot 4 cm below the centre of mass
    pivot = np.asarray(st.pivot_offset_m)
    duty = duty_input(vehicle, cv, amplitude=0.02)
    arms = [u.arm_m - pivot for u in vehicle.units]
    m, g = vehicle.mass_kg, G0
    c = -pivot  # centre of mass seen from the pivot
    inertia = vehicle.inertia[1, 1] + st.added_inertia_kgm2 + m * (pivot[0] ** 2 + pivot[2] ** 2)

    def rhs(_, y, f, mom):
        th, w = y
        gravity = np.cross(c, m * np.array([-g * np.sin(th), 0.0, g * np.cos(th)]))[1]
        friction = st.viscous_nms_rad * w + st.coulomb_nm * np.tanh(w / 0.01)
        return [w, (mom[1] + gravity - friction) / inertia]

    ref = _piecewise(rhs, lambda d: unit_wrench(vehicle, d, vehicle.spec.battery.voltage_full_v,
                                                arms), duty, [0.05, 0.0])
    s0 = np.zeros(9)
    s0[:4] = Rotation.from_euler("ZYX", [0, 0.05, 0]).as_quat()[[3, 0, 1, 2]]
    got = kernel_open_loop(vehicle, cv, "stand-pitch", duty, s0)
    np.testing.assert_allclose(got[:, 1], ref[:, 0], atol=1e-7)
    np.testing.assert_allclose(got[:, 4], ref[:, 1], atol=1e-6)


def test_motor_lag_against_the_continuous_lag(kruk):
    vehicle, cv = kruk
    rise, fall = 0.06, 0.09
    d_cmd = np.repeat([[0.5], [0.8], [0.4]], N // 3 + 1, axis=0)[:N] * np.ones(cv.n_motors)
    got = kernel_open_loop(vehicle, cv, "vertical", d_cmd, np.array([1.0, 0, 0, 0, 0, 0, 0, 0, 0]),
                           SimOptions(noise=False, motor_lag_s=(rise, fall), substeps=8))

    def rhs(t, y):
        k = min(int(t * RATE), N - 1)
        d = y[2:]
        tau = np.where(d_cmd[k] > d, rise, fall)
        f, _ = unit_wrench(vehicle, d, vehicle.spec.battery.voltage_full_v)
        return np.concatenate([[y[1], G0 + f[2] / vehicle.mass_kg], (d_cmd[k] - d) / tau])

    out = [np.zeros(2)]
    y = np.zeros(2 + cv.n_motors)
    y[2:] = d_cmd[0]  # the kernel starts the motors at their first command
    for k in range(N - 1):
        y = solve_ivp(rhs, (k / RATE, (k + 1) / RATE), y, rtol=1e-9, atol=1e-11).y[:, -1]
        out.append(y[:2])
    ref = np.array(out)
    # forces are held over each physics sub-step: first-order error in h / tau
    np.testing.assert_allclose(got[:, 7], ref[:, 1], atol=0.01 * np.ptp(ref[:, 1]))


@pytest.mark.parametrize("plant", ["full", "vertical", "roll", "yaw", "stand-pitch"])
def test_a_run_continued_from_the_state_it_returns_is_the_one_run(kruk, plant):
    """The kernel takes its state and returns it: two runs, the second from the first's
    final state, give the one run's outputs and final state (one-axis plants to rounding:
    their angle goes back into the quaternion). The state is the body's: like the motors'
    lag, the rotors' speed is not in it (a run starts with its rotors at its first
    command's speed), so this runs without their momentum."""
    vehicle, cv = kruk
    duty = duty_input(vehicle, cv)
    s0 = np.array([1.0, 0, 0, 0, 0.2, -0.1, 0.3, -2.0, 0.1])
    s0[:4] = Rotation.from_euler("ZYX", [0.1, 0.05, -0.08]).as_quat()[[3, 0, 1, 2]]
    bare = SimOptions(noise=False, motor_lag=False, rotor_inertia=False)
    whole, end = kernel_run(cv, plant, duty, s0, bare)
    cut = N // 2
    first, mid = kernel_run(cv, plant, duty[:cut], s0, bare)
    second, end2 = kernel_run(cv, plant, duty[cut:], mid, bare)
    assert end.shape == (9,) and abs(np.linalg.norm(end[:4]) - 1.0) < 1e-12
    np.testing.assert_array_equal(first, whole[:cut])
    if plant in ("full", "vertical"):
        np.testing.assert_array_equal(second, whole[cut:])
        np.testing.assert_array_equal(end2, end)
    else:
        np.testing.assert_allclose(second, whole[cut:], rtol=0, atol=1e-12)
        np.testing.assert_allclose(end2, end, rtol=0, atol=1e-12)
    assert not np.array_equal(end, s0)  # the state really moved
