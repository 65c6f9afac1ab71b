"""The rigid body: a torque-free body keeps its angular momentum and energy; the gyroscopic
term has the sign of Euler's equation."""
from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from cases import quad_x_doc, square_law_single, write_vehicle
from rotortune.airframe.vehicle import load_vehicle
from rotortune.control.layout import N_GAINS
from rotortune.core.units import G0
from rotortune.dynamics.compile import SimOptions, compile_vehicle, options_vector
from rotortune.dynamics.kernel import full_derivative, run
from rotortune.sim.run import plant_arrays

INERTIA = np.array([[0.30, 0.00, 0.02], [0.00, 0.40, 0.00], [0.02, 0.00, 0.65]])


def test_gyroscopic_coupling_by_hand():
    # I = diag(1, 2, 3), w = (0, 2, 3): w x (I w) = (2*9 - 3*4, 0, 0) = (6, 0, 0) -> p' = -6
    inertia = np.diag([1.0, 2.0, 3.0])
    s = np.array([1.0, 0, 0, 0, 0.0, 2.0, 3.0, 0.0, 0.0])
    ds = np.zeros(9)
    inv = np.linalg.inv(inertia)
    full_derivative(s, np.zeros(3), np.zeros(3), inertia, inv, 1.0, np.zeros(3), ds)
    np.testing.assert_allclose(ds[4:7], [-6.0, 0.0, 0.0])
    # (Iyy - Izz) q r / Ixx, Euler's equation for principal axes
    assert ds[4] == (2.0 - 3.0) * 2.0 * 3.0 / 1.0
    assert ds[8] == G0  # no force: free fall in NED
    # rotors' momentum h = (0, 0, 0.5): w x h = (2 * 0.5, 0, 0) -> p' = -6 - 1 = -7
    full_derivative(s, np.zeros(3), np.zeros(3), inertia, inv, 1.0, np.array([0, 0, 0.5]), ds)
    np.testing.assert_allclose(ds[4:7], [-7.0, 0.0, 0.0])


def test_torque_free_body_conserves_momentum_and_energy(tmp_path):
    doc = quad_x_doc()
    doc["inertia_kgm2"] = {"xx": 0.30, "yy": 0.40, "zz": 0.65, "xz": 0.02}
    vehicle = load_vehicle(write_vehicle(tmp_path, doc, {"single": square_law_single(20.0, 0.4)}))
    cv = compile_vehicle(vehicle)
    n = 2000  # 5 s; thrust k d² is exactly 0 at duty 0: no force, no torque
    s0 = np.zeros(9)
    s0[:4] = Rotation.from_euler("ZYX", [0.3, -0.2, 0.1]).as_quat()[[3, 0, 1, 2]]
    s0[4:7] = [1.5, -2.0, 3.0]  # tumbling about no principal axis
    options = options_vector(cv, "full", 400.0, n / 400.0,
                             SimOptions(noise=False, motor_lag=False, angle_limit_rad=10.0,
                                        rate_limit_rad_s=100.0), None)
    true = np.zeros((n, 8))
    empty = np.zeros((0, 0))
    steps, stable, *_ = run(plant_arrays(cv), np.zeros(N_GAINS), options, np.zeros((n, 4)),
                            np.zeros((n, 9)), np.zeros(9), s0, np.zeros((n, cv.n_motors)), empty,
                            true, empty, empty, np.zeros(0), np.zeros(0, dtype=np.int8))
    assert steps == n
    w = true[:, 3:6]
    rot = Rotation.from_euler("ZYX", np.column_stack([true[:, 2], true[:, 1], true[:, 0]]))
    momentum_world = rot.apply(w @ INERTIA.T)
    energy = 0.5 * np.einsum("ij,jk,ik->i", w, INERTIA, w)
    np.testing.assert_allclose(momentum_world, np.broadcast_to(momentum_world[0], w.shape),
                               atol=1e-9)
    np.testing.assert_allclose(energy, energy[0], rtol=1e-10)
    assert np.ptp(w[:, 0]) > 0.1  # the body rate really changes (tumbling)
