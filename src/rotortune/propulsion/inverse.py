"""The inverse of a unit model: the duty that gives a thrust, along a duty path.

Solved by a bracketed secant (Illinois) search on the compiled model
(`rotortune.propulsion.compiled`), so it is the same inverse the kernels use.

Examples
--------
>>> from rotortune.airframe.vehicle import load_vehicle
>>> single = load_vehicle("kruk").units[1].model
>>> d = duty_for_thrust(single, [5.0], 24.0)
>>> bool(abs(single.thrust(d, 24.0)[0] - 5.0) < 1e-6)
True
"""
from __future__ import annotations

import numpy as np

from rotortune.propulsion.compiled import duty_for_thrust_many, pack
from rotortune.propulsion.model import UnitModel, path_direction


def duty_for_thrust(model: UnitModel, thrust_n, voltage_v, *,
                    lower_ratio: float = 1.0) -> np.ndarray:
    """Duty that gives `thrust_n` at `voltage_v`: the inverse model.

    The duty moves along a path from 0 to full: a single unit's duty, or for a coaxial
    unit the upper duty with the lower at ``lower_ratio`` times it (the larger of the two
    reaching 1 at full). Thrust below the path's least (or above its greatest) gives the
    end of the path, so the result is always a valid duty.

    Returns
    -------
    ndarray, shape (n,) for single units, (n, 2) for coaxial units.
    """
    t = np.atleast_1d(np.asarray(thrust_n, dtype=float))
    v = np.broadcast_to(np.asarray(voltage_v, dtype=float), t.shape).copy()
    s = duty_for_thrust_many(pack(model), t.ravel(), v.ravel(), float(lower_ratio))
    if model.kind == "single":
        return s.reshape(t.shape)
    au, al = path_direction(lower_ratio)
    return np.stack([s * au, s * al], axis=-1).reshape(t.shape + (2,))
