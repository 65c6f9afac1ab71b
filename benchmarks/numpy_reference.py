"""The speed reference: the same full closed loop written straightforwardly in numpy and
stepped from Python, as one would before compiling it.

Not a test oracle (the tests check the kernel against solve_ivp and python-control); it is
what `benchmarks/run.py` divides by. Same structure as the kernel: noisy sensors, cascade PIDs,
pseudo-inverse mixer, each unit's inverse model (interpolated on a duty grid evaluated with
the models' numpy `evaluate`), unit forces from the models, RK4 sub-steps of Euler's equation.
"""
from __future__ import annotations

import numpy as np

from rotortune.control.layout import F0, N_GAIN
from rotortune.core.units import G0
from rotortune.dynamics.compile import compile_vehicle, gains_vector


class NumpyFullPlant:
    """Full attitude + vertical closed loop of a vehicle, one Python call per control step."""

    def __init__(self, vehicle, loop_rate_hz=400.0, substeps=4, seed=0):
        self.v = vehicle
        self.cv = compile_vehicle(vehicle)
        self.g = gains_vector(vehicle.spec.controller)[:F0].reshape(4, N_GAIN)
        self.dt = 1.0 / loop_rate_hz
        self.sub = substeps
        self.rng = np.random.default_rng(seed)
        self.voltage = vehicle.spec.battery.voltage_full_v
        self.grid = np.linspace(0.0, 1.0, 201)
        self.state = np.array([1.0, 0, 0, 0, 0, 0, 0, 0, 0])
        self.integ = np.zeros(4)
        self.prev = np.zeros(4)
        self.inertia = vehicle.inertia
        self.inv = np.linalg.inv(self.inertia)
        sd = self.cv.noise_sd
        self.sd = np.array([sd[0]] * 3 + [sd[1]] * 3 + [sd[2], sd[3]])

    def _euler(self, q):
        w, x, y, z = q
        return np.array([np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y)),
                         np.arcsin(np.clip(2 * (w * y - z * x), -1, 1)),
                         np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))])

    def _duty(self, unit, thrust, torque):
        m = unit.model
        if unit.kind == "single":
            t = m.thrust(self.grid, self.voltage)
            return [np.interp(thrust, t, self.grid)]
        pairs = np.column_stack([self.grid, self.grid])
        s = np.interp(thrust, m.thrust(pairs, self.voltage), self.grid)
        return [s, s]

    def _wrench(self, duty):
        f, mom = np.zeros(3), np.zeros(3)
        for u in self.v.units:
            d = duty[list(u.spec.motors)]
            d = d if u.kind == "coaxial" else d[0]
            t, q = u.model.thrust(d, self.voltage)[0], u.model.torque(d, self.voltage)[0]
            f += t * u.axis
            mom += t * np.cross(u.arm_m, u.axis) + u.spin_sign[0] * q * u.axis
        return f, mom

    def _deriv(self, s, f, mom):
        q, w = s[:4], s[4:7]
        qw, qx, qy, qz = q
        dq = 0.5 * np.array([-qx * w[0] - qy * w[1] - qz * w[2], qw * w[0] + qy * w[2] - qz * w[1],
                             qw * w[1] - qx * w[2] + qz * w[0], qw * w[2] + qx * w[1] - qy * w[0]])
        dw = self.inv @ (mom - np.cross(w, self.inertia @ w))
        fz = (2 * (qx * qz - qw * qy) * f[0] + 2 * (qy * qz + qw * qx) * f[1]
              + (1 - 2 * (qx * qx + qy * qy)) * f[2])
        return np.concatenate([dq, dw, [s[8], G0 + fz / self.v.mass_kg]])

    def step(self, ref):
        s = self.state
        e = self._euler(s[:4])
        meas = np.concatenate([e, s[4:7], [-s[7], s[8]]]) + self.sd * self.rng.standard_normal(8)
        demand = np.zeros(4)
        for lp in range(4):
            g = self.g[lp]
            if lp < 3:
                err = (ref[lp] - meas[lp] + np.pi) % (2 * np.pi) - np.pi
                sp, y = g[0] * err, meas[3 + lp]
            else:
                sp, y = -g[0] * (ref[3] - meas[6]), meas[7]
            e_in = sp - y
            self.integ[lp] = np.clip(self.integ[lp] + g[2] * e_in * self.dt, -g[6], g[6])
            d = -(y - self.prev[lp]) / self.dt
            self.prev[lp] = y
            demand[lp] = g[1] * e_in + self.integ[lp] + g[3] * d
        tilt = np.cos(meas[0]) * np.cos(meas[1])
        demand[3] = (self.cv.hover_thrust_n - demand[3]) / max(tilt, 0.5)
        act = self.cv.pinv @ demand
        duty = np.zeros(self.cv.n_motors)
        for j, u in enumerate(self.v.units):
            for m, d in zip(u.spec.motors, self._duty(u, max(act[j], 0.0), 0.0)):
                duty[m] = d
        f, mom = self._wrench(duty)
        h = self.dt / self.sub
        for _ in range(self.sub):
            k1 = self._deriv(s, f, mom)
            k2 = self._deriv(s + 0.5 * h * k1, f, mom)
            k3 = self._deriv(s + 0.5 * h * k2, f, mom)
            k4 = self._deriv(s + h * k3, f, mom)
            s = s + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
            s[:4] /= np.linalg.norm(s[:4])
        self.state = s
        return s
