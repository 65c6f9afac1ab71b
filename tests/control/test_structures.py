"""The PX4 and ArduPilot structures in the compiled loop, against independent references.

- PX4's sequential desaturation against a plain re-implementation of the firmware's
  ``mixAirmodeDisabled`` written out below; the THR_MDL_FAC and MOT_THST_EXPO curves
  against `rotortune.firmware`'s (numpy) versions; ArduPilot's mixer on hand-computed cases.
- A single-axis PX4 rate/attitude loop against python-control: with square-law units and
  THR_MDL_FAC = 1 the output path is exactly linear, so the kernel must reproduce the
  discrete loop PX4 runs (P on the error, the integrator updated after the output, D on the
  measured rate through the LowPassFilter2p biquad).
"""
from __future__ import annotations

import numpy as np
import pytest

import control as ct
from cases import (
    python_control_cascade,
    quad_x_doc,
    square_law_single,
    step_scenario,
    write_vehicle,
)
from rotortune.airframe.vehicle import Controller, load_vehicle
from rotortune.control import ardupilot, attitude, px4
from rotortune.control.layout import F0, F_CURVE, G_D, G_I, G_OUTER, G_P, N_GAIN
from rotortune.control.structures import firmware_gains, firmware_params, output_scale
from rotortune.dynamics.compile import SimOptions, gains_vector
from rotortune.dynamics.kernel import butterworth2, sqrt_controller
from rotortune.firmware import ardupilot as ap_params
from rotortune.firmware import px4 as px4_params
from rotortune.sim.run import compiled, simulate

DT = 1 / 400.0


def _oracle_px4(mix, c):
    """mixAirmodeDisabled + mixYaw of ControlAllocationSequentialDesaturation, plainly."""
    def gain(col, u, hi):
        k_min = k_max = 0.0
        for i in range(len(u)):
            if abs(col[i]) < 0.2:
                continue
            for bound, out in ((0.0, u[i] < 0.0), (hi, u[i] > hi)):
                if out:
                    k = (bound - u[i]) / col[i]
                    k_min, k_max = min(k_min, k), max(k_max, k)
        return k_min + k_max

    def desat(u, col, increase_only=False, hi=1.0):
        g = gain(col, u, hi)
        if increase_only and g < 0:
            return u
        u = u + g * col
        return u + 0.5 * gain(col, u, hi) * col

    u = mix[:, 0] * c[0] + mix[:, 1] * c[1] + mix[:, 3] * c[3]
    u = desat(u, mix[:, 3], True)
    u = desat(u, mix[:, 0])
    u = desat(u, mix[:, 1])
    u = u + mix[:, 2] * c[2]
    u = desat(u, mix[:, 2], hi=1.15)
    u = desat(u, mix[:, 3], True)
    return np.clip(u, 0.0, 1.0)


@pytest.mark.parametrize("name", ["falcon-v5", "kruk"])
def test_px4_desaturation_matches_the_firmware_sequence(name):
    cv = compiled(load_vehicle(name))
    rng = np.random.default_rng(3)
    out, unalloc = np.zeros(cv.n_motors), np.zeros(4)
    for _ in range(300):
        c = np.array([*rng.uniform(-0.8, 0.8, 3), -rng.uniform(0.05, 1.0)])
        px4.allocate(cv.px4_mix, cv.px4_alloc, c, out, unalloc)
        np.testing.assert_allclose(out, _oracle_px4(cv.px4_mix, c), atol=1e-12)


def test_px4_unsaturated_allocation_delivers_the_demand():
    cv = compiled(load_vehicle("kruk"))
    out, unalloc = np.zeros(cv.n_motors), np.zeros(4)
    c = np.array([0.05, -0.04, 0.02, -0.5])
    assert not px4.allocate(cv.px4_mix, cv.px4_alloc, c, out, unalloc)
    np.testing.assert_allclose(out, cv.px4_mix @ c, atol=1e-12)
    np.testing.assert_allclose(unalloc, 0.0, atol=1e-9)
    # a roll demand beyond reach is reported as unallocated in its own direction
    c = np.array([3.0, 0.0, 0.0, -0.5])
    assert px4.allocate(cv.px4_mix, cv.px4_alloc, c, out, unalloc)
    assert unalloc[0] > 0.5 and 0.0 <= out.min() and out.max() <= 1.0


@pytest.mark.parametrize("fac", [0.0, 0.3, 0.7, 1.0])
def test_thrust_curves_match_the_parameter_side(fac):
    t = np.linspace(0.0, 1.0, 41)
    np.testing.assert_allclose([px4.command_for_thrust(x, fac) for x in t],
                               px4_params.thrust_to_command(fac, t), atol=1e-12)
    for volts in (25.2, 23.0, 21.0):
        batt = volts / 25.2
        mine = [ardupilot.actuator_for_thrust(x, fac, batt, 0.15, 0.95) for x in t]
        np.testing.assert_allclose(mine, ap_params.thrust_to_actuator(
            t, fac, volts, 25.2, 21.0, 0.15, 0.95), atol=1e-12)


def test_ardupilot_mixer_hand_computed_quad_x():
    # AP_MotorsMatrix quad X (motors 1..4 at 45, -135, -45, 135 deg), factors normalised to 0.5
    f = np.array([[-0.5, 0.5, 0.5, 1.0], [0.5, -0.5, 0.5, 1.0],
                  [0.5, 0.5, -0.5, 1.0], [-0.5, -0.5, -0.5, 1.0]])
    out, lim = np.zeros(4), np.zeros(4)
    # in range: throttle + factor-weighted demands, nothing limited
    assert not ardupilot.mix(f, 0.1, -0.05, 0.02, 0.4, 0.45, 1.0, 0.2, out, lim)
    np.testing.assert_allclose(out, 0.4 + f[:, :3] @ [0.1, -0.05, 0.02], atol=1e-12)
    # yaw beyond the room left at the best throttle (0.5 +- 0.05 roll): limited to 0.45 / 0.5
    assert ardupilot.mix(f, 0.1, 0.0, 2.0, 0.5, 0.5, 1.0, 0.2, out, lim)
    assert lim[2] == 1.0
    yaw = (out - 0.5 - f[:, 0] * 0.1) / f[:, 2]
    np.testing.assert_allclose(yaw, 0.9, atol=1e-12)
    # roll + pitch wider than the range: scaled to fit 0..1, all three axes flagged
    ardupilot.mix(f, 1.5, 1.5, 0.0, 0.5, 0.5, 1.0, 0.2, out, lim)
    assert lim[0] == lim[1] == 1.0 and out.min() == pytest.approx(0.0) \
        and out.max() == pytest.approx(1.0)


def test_sqrt_controller_hand_values():
    p, limit = 4.5, np.deg2rad(550.0)
    linear = limit / p**2
    assert sqrt_controller(0.5 * linear, p, limit, DT) == pytest.approx(0.5 * linear * p)
    e = 2.0 * linear
    assert sqrt_controller(e, p, limit, DT) == pytest.approx(np.sqrt(2 * limit * (e - linear / 2)))
    assert sqrt_controller(-e, p, limit, DT) == pytest.approx(
        -np.sqrt(2 * limit * (e - linear / 2)))
    assert sqrt_controller(0.3, p, 0.0, DT) == pytest.approx(1.35)
    assert sqrt_controller(1e-6, 1e6, 0.0, DT) == pytest.approx(1e-6 / DT)  # one period at most


def test_parameters_round_trip_through_the_gains_vector():
    params = {"MC_ROLLRATE_K": 2.0, "MC_ROLLRATE_P": 0.1, "MC_ROLLRATE_I": 0.05,
              "MC_ROLLRATE_D": 0.002, "MC_ROLL_P": 7.0, "THR_MDL_FAC": 0.4}
    g = firmware_gains("px4", params)
    assert (g[G_P], g[G_I], g[G_D], g[G_OUTER]) == pytest.approx((0.2, 0.1, 0.004, 7.0))
    assert g[F0 + F_CURVE] == pytest.approx(0.4)
    back = firmware_params("px4", g, params)
    for name, value in params.items():
        assert back[name] == pytest.approx(value)
    ap = {"PSC_ACCZ_P": 0.6, "PSC_ACCZ_I": 1.2, "PSC_VELZ_P": 4.0, "ATC_RAT_YAW_P": 0.3}
    g = firmware_gains("ardupilot", ap)
    b = 3 * N_GAIN
    assert (g[b + G_P], g[b + G_I]) == pytest.approx((0.06, 0.12))  # 0.001 / cm -> per m
    back = firmware_params("ardupilot", g, ap)
    assert {k: back[k] for k in ap} == pytest.approx(ap)


def _lpf2p(cutoff_hz):
    """PX4's / ArduPilot's LowPassFilter2p as a transfer function."""
    c = np.zeros(5)
    butterworth2(DT, cutoff_hz, c)
    return ct.tf([c[0], c[1], c[2]], [1, c[3], c[4]], DT)


def _python_control_px4_step(inertia, k_torque, kth, kp, ki, kd, fc, n, step, gyro_hz=0.0):
    z = ct.tf([1, 0], [1], DT)
    pi = kp + ki * DT / (z - 1)                  # the output uses last period's integrator
    d = -kd * _lpf2p(fc) * (z - 1) / (DT * z)    # on the measured rate
    return python_control_cascade(k_torque / inertia, kth, pi, d, DT, n, step,
                                  _lpf2p(gyro_hz) if gyro_hz else None)


@pytest.mark.parametrize("kth, kp, ki, kd, fc, gyro_hz", [(6.5, 0.15, 0.2, 0.003, 30.0, 0.0),
                                                          (4.0, 0.25, 0.0, 0.002, 60.0, 0.0),
                                                          (5.0, 0.05, 0.05, 0.0005, 30.0, 80.0)])
def test_px4_roll_step_matches_python_control(tmp_path, kth, kp, ki, kd, fc, gyro_hz):
    vehicle = load_vehicle(write_vehicle(tmp_path, quad_x_doc(),
                                         {"single": square_law_single(40.0, 0.8)}))
    params = {"MC_ROLL_P": kth, "MC_ROLLRATE_P": kp, "MC_ROLLRATE_I": ki, "MC_ROLLRATE_D": kd,
              "IMU_DGYRO_CUTOFF": fc, "THR_MDL_FAC": 1.0, "MPC_THR_HOVER": 0.35,
              "MC_ROLLRATE_MAX": 1800.0, "IMU_GYRO_CUTOFF": gyro_hz}
    ctl = Controller(structure="px4", params=params)
    n, step = 800, 0.005  # small: PX4's integrator fade (1 - (e / 400 deg/s)²) stays ~1
    tr = simulate(vehicle, step_scenario("roll", step, n * DT), ctl, plant="axis", axis="roll",
                  options=SimOptions(noise=False, motor_lag=False, gyro_cutoff_hz=0.0))
    assert tr.stable and not tr.saturated.any()
    g = gains_vector(ctl, vehicle)
    k_torque = output_scale(compiled(vehicle), g, vehicle.spec.battery.voltage_full_v)[0]
    ref = _python_control_px4_step(vehicle.inertia[0, 0], k_torque, kth, kp, ki, kd, fc, n, step,
                                   gyro_hz)
    np.testing.assert_allclose(tr.true["roll_rad"], ref, atol=2e-4 * step)


@pytest.mark.parametrize("structure", ["px4", "ardupilot"])
@pytest.mark.parametrize("name", ["falcon-v5", "kruk"])
def test_firmware_defaults_fly_the_reference_vehicles(structure, name):
    vehicle = load_vehicle(name)
    tr = simulate(vehicle, "full-manoeuvre", Controller(structure=structure, params={}),
                  plant="full", seed=2)
    assert tr.stable
    for axis in ("roll", "pitch"):
        ref, y = tr.response(axis)
        late = tr.time > tr.time[-1] - 0.5
        assert np.abs(ref[late] - y[late]).max() < np.deg2rad(2.0)
    # the derived hover collective holds the altitude
    ref, y = tr.response("vertical")
    assert abs(ref[-1] - y[-1]) < 0.15


@pytest.mark.parametrize("accz_p, accz_i, accz_d, flte", [(0.5, 1.0, 0.0, 20.0),
                                                          (1.0, 2.0, 0.0, 10.0)])
def test_ardupilot_vertical_loops_match_python_control(tmp_path, accz_p, accz_i, accz_d, flte):
    """AC_PosControl on a square-law quad with MOT_THST_EXPO 1 and spin 0..1: the throttle
    is then linear in thrust, and the kernel's altitude step must be python-control's loop:
    altitude P -> climb rate, velocity P -> acceleration target, the acceleration PID (error
    filter, I updated before the output, D on the filtered error) on the accelerometer, which
    reads the previous period's acceleration."""
    k, mass = 30.0, 2.0
    vehicle = load_vehicle(write_vehicle(tmp_path, quad_x_doc(mass=mass),
                                         {"single": square_law_single(k, 0.8)}))
    hover = mass * 9.80665 / (4 * k)
    params = {"PSC_POSZ_P": 1.0, "PSC_VELZ_P": 5.0, "PSC_ACCZ_P": accz_p, "PSC_ACCZ_I": accz_i,
              "PSC_ACCZ_D": accz_d, "PSC_ACCZ_FLTE": flte, "PSC_ACCZ_FLTD": 0.0,
              "MOT_THST_EXPO": 1.0, "MOT_SPIN_MIN": 0.0, "MOT_SPIN_MAX": 1.0,
              "MOT_THST_HOVER": hover, "MOT_BAT_VOLT_MAX": 0.0}
    n, step = 1600, 0.2
    tr = simulate(vehicle, step_scenario("vertical", step, n * DT, t0_s=0.05),
                  Controller(structure="ardupilot", params=params),
                  plant="axis", axis="vertical", options=SimOptions(noise=False, motor_lag=False))
    assert tr.stable and not tr.saturated.any()

    gain = 4 * k / mass                           # m/s² per unit throttle
    plant = ct.ss([[1, DT, 0], [0, 1, 0], [0, 0, 0]], [[DT * DT / 2 * gain], [DT * gain], [1]],
                  [[0, 0, gain], [0, 1, 0], [1, 0, 0]], np.zeros((3, 1)), DT,
                  inputs="u", outputs=["acc", "vel", "alt"])
    z = ct.tf([1, 0], [1], DT)
    alpha = DT / (DT + 1 / (2 * np.pi * flte))
    pid = 0.1 * (accz_p + accz_i * DT * z / (z - 1) + accz_d * (z - 1) / (DT * z))
    c = ct.tf2ss(ct.minreal(alpha * z / (z - (1 - alpha)) * pid, verbose=False))
    blocks = [plant, ct.ss(c.A, c.B, c.C, c.D, DT, inputs="e", outputs="u"),
              ct.summing_junction(inputs=["r", "-alt"], output="aerr", dt=DT),
              ct.ss([], [], [], [[1.0]], DT, inputs="aerr", outputs="vt"),
              ct.summing_junction(inputs=["vt", "-vel"], output="verr", dt=DT),
              ct.ss([], [], [], [[5.0]], DT, inputs="verr", outputs="at"),
              ct.summing_junction(inputs=["at", "-acc"], output="e", dt=DT)]
    loop = ct.interconnect(blocks, inputs="r", outputs="alt", dt=DT)
    r = np.where(np.arange(n) * DT >= 0.05, step, 0.0)
    ref = ct.forced_response(loop, np.arange(n) * DT, r).outputs
    np.testing.assert_allclose(tr.true["altitude_m"], ref, atol=1e-6 * step)


def test_ardupilot_vertical_gain_margin_is_where_the_kernel_starts_to_oscillate(tmp_path):
    """The linearised margins of ArduPilot's vertical loops (tuning.margins) against the kernel:
    the acceleration PID scaled by 0.8x the predicted gain margin settles, by 1.25x it
    oscillates (the loop is linear up to the throttle limits here, see above)."""
    from rotortune.tuning.margins import loop_margins
    from rotortune.tuning.procedure import plant_scale

    k, mass = 30.0, 2.0
    vehicle = load_vehicle(write_vehicle(tmp_path, quad_x_doc(mass=mass),
                                         {"single": square_law_single(k, 0.8)}))
    base = {"PSC_ACCZ_P": 0.5, "PSC_ACCZ_I": 1.0, "PSC_ACCZ_FLTE": 20.0,
            "MOT_THST_EXPO": 1.0, "MOT_SPIN_MIN": 0.0, "MOT_SPIN_MAX": 1.0,
            "MOT_THST_HOVER": mass * 9.80665 / (4 * k), "MOT_BAT_VOLT_MAX": 0.0}
    ctl = Controller(structure="ardupilot", params=base)
    g = gains_vector(ctl, vehicle)
    inner, _ = loop_margins(plant_scale(vehicle, g)[3], g, "vertical", dt=DT)
    factor = 10 ** (inner.gain_margin_db / 20)
    assert 1.5 < factor < 10 and inner.phase_margin_deg > 45
    swing = {}
    for f in (0.8, 1.25):
        scaled = {**base, "PSC_ACCZ_P": 0.5 * f * factor, "PSC_ACCZ_I": 1.0 * f * factor}
        tr = simulate(vehicle, "climb-step", Controller(structure="ardupilot", params=scaled),
                      plant="axis", axis="vertical",
                      options=SimOptions(noise=False, motor_lag=False))
        swing[f] = np.ptp(tr.duty[-200:, 0])  # the last half second
    assert swing[0.8] < 1e-3 < 0.1 < swing[1.25]


def _px4_attitude_oracle(q, qd, gains, yaw_weight):
    """PX4's AttitudeControl::update with scipy rotations: the shortest rotation of the thrust
    axis first, then the yaw error scaled by the weight, the error as 2 sin(angle / 2) axis."""
    from scipy.spatial.transform import Rotation

    ez, ezd = q.apply([0, 0, 1]), qd.apply([0, 0, 1])
    axis = np.cross(ez, ezd)
    s = np.linalg.norm(axis)
    red = Rotation.from_rotvec(axis / s * np.arctan2(s, ez @ ezd)) if s > 1e-12 \
        else Rotation.identity()
    qd_red = red * q
    yaw_err = (qd_red.inv() * qd).as_rotvec()[2]   # a rotation about z: the axes agree
    e = (q.inv() * qd_red * Rotation.from_rotvec([0, 0, yaw_weight * yaw_err])).as_rotvec()
    angle = np.linalg.norm(e)
    eq = 2 * np.sin(angle / 2) * e / angle if angle > 0 else e
    return eq * np.array([gains[0], gains[1], gains[2] / yaw_weight])


def test_px4_attitude_law_matches_an_independent_implementation():
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(4)
    out = np.zeros(3)
    gains = (6.5, 6.0, 2.8)
    for _ in range(200):
        a = np.r_[rng.uniform(-1.0, 1.0, 2), rng.uniform(-np.pi, np.pi)]
        b = np.r_[rng.uniform(-1.0, 1.0, 2), rng.uniform(-np.pi, np.pi)]
        w = rng.uniform(0.2, 1.0)
        qm = attitude.euler_quaternion(*a)
        qd = attitude.euler_quaternion(*b)
        attitude.px4_rates(*qm, *qd, *gains, w, out)
        # scipy's extrinsic xyz = intrinsic ZYX; scalar-last quaternions
        q_ref, qd_ref = (Rotation.from_euler("ZYX", x[::-1]) for x in (a, b))
        np.testing.assert_allclose(np.r_[qm[1:], qm[0]], q_ref.as_quat() * np.sign(
            q_ref.as_quat()[3] * qm[0]), atol=1e-12)
        np.testing.assert_allclose(out, _px4_attitude_oracle(q_ref, qd_ref, gains, w), atol=1e-9)
    # small errors: per axis P (yaw too: the weight is compensated in the gain)
    attitude.px4_rates(*attitude.euler_quaternion(0, 0, 0),
                       *attitude.euler_quaternion(1e-4, -2e-4, 3e-4),
                       *gains, 0.4, out)
    np.testing.assert_allclose(out, np.array(gains) * [1e-4, -2e-4, 3e-4], rtol=1e-3)


def test_ardupilot_attitude_error_matches_an_independent_implementation():
    """thrust_heading_rotation_angles with scipy rotations: the thrust vector's shortest
    rotation (in the body frame) gives x, y; the heading left after it gives z, limited."""
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(5)
    out = np.zeros(3)
    for _ in range(200):
        a = np.r_[rng.uniform(-1.0, 1.0, 2), rng.uniform(-np.pi, np.pi)]
        b = np.r_[rng.uniform(-1.0, 1.0, 2), rng.uniform(-np.pi, np.pi)]
        limit = rng.choice([0.0, 0.3])
        attitude.ardupilot_error(*attitude.euler_quaternion(*a), *attitude.euler_quaternion(*b),
                                 limit, out)
        q, qd = (Rotation.from_euler("ZYX", x[::-1]) for x in (a, b))
        up_b, up_t = q.apply([0, 0, -1]), qd.apply([0, 0, -1])
        axis = np.cross(up_b, up_t)
        angle = np.arccos(np.clip(up_b @ up_t, -1, 1))
        corr = Rotation.from_rotvec(q.inv().apply(axis / np.linalg.norm(axis)) * angle)
        ez = (corr.inv() * q.inv() * qd).as_rotvec()[2]
        want = np.r_[corr.as_rotvec()[:2], np.clip(ez, -limit, limit) if limit else ez]
        np.testing.assert_allclose(out, want, atol=1e-9)
