"""First-order Takagi-Sugeno fuzzy model of a coaxial unit.

Gaussian membership functions on the two duties only; each rule's consequent is linear in
(duty_upper, duty_lower, voltage - v_ref, 1). Voltage stays out of the memberships because
bench data has only two or three voltages and memberships on voltage over-fit between them.
Fitted by fuzzy c-means, then nonlinear least squares on centres and widths with the
consequents re-solved by linear least squares at every step (variable projection, on the
exact Jacobian), with a weak pull of the memberships towards the clustering that makes the
minimum unique: the same predictions on any CPU.

Examples
--------
>>> from rotortune.propulsion.model import ValidityBox
>>> z, centres = np.array([[0.0, 0.0], [0.5, 0.5]]), np.array([[0.0, 0.0], [1.0, 1.0]])
>>> firing(z, centres, np.full((2, 2), 0.5)).round(4)  # each row sums to 1
array([[0.982, 0.018],
       [0.5  , 0.5  ]])

Three rules fitted to a 6 x 6 grid of a coaxial pair whose lower rotor gives 80 %:

>>> g = np.linspace(0.0, 1.0, 6)
>>> du, dl = (a.ravel() for a in np.meshgrid(g, g))
>>> x = np.column_stack([du, dl, np.full(du.size, 24.0)])
>>> m = TakagiSugenoModel.fit(x, {"thrust_n": 20 * du**2 + 16 * dl**2}, ValidityBox.of(x),
...                           rules=3)
>>> m.rules, m.outputs, m.centres.shape
(3, ('thrust_n',), (3, 2))
>>> m.thrust([[1.0, 1.0], [0.5, 0.0], [0.3, 0.7]], 24.0).round(1)  # 36, 5, 9.64: to 0.05 N
array([36. ,  5. ,  9.6])
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from rotortune.propulsion.model import UnitModel

_RIDGE = 1e-8  # keeps the consequent solve well posed where a rule sees few points

#: Weight of the pull of the memberships (centres, log-widths) towards the clustering's start,
#: per residual. The fit error alone is flat along directions where centres and widths trade
#: off, and a solver stopped there lands wherever rounding steers it (another CPU's BLAS moved
#: Falcon V5's current predictions by 0.08 A, beyond the fit's RMSE of 0.05 A). With the pull
#: the problem has one minimum near the start, which the solver, on the exact Jacobian, reaches
#: to its tolerance: across OpenBLAS kernels (Haswell, SkylakeX, Prescott) and seeds 0-9 of
#: both reference vehicles the predictions agree to 1.2e-5 of the fit's RMSE, and the fit RMSE
#: stays within the spread across seeds of the unregularised fit.
MEMBERSHIP_PULL = 1e-4
#: the most residual evaluations of the solve (it converges in 30-350)
_SOLVER_EVALUATIONS = 1000


def firing(z: np.ndarray, centres: np.ndarray, widths: np.ndarray) -> np.ndarray:
    """Normalised rule firing strengths, shape (n, rules), rows summing to 1.

    Computed in the log domain so points far from every centre still get finite weights.
    """
    d = (z[:, None, :] - centres[None, :, :]) / widths[None, :, :]
    log_mu = -0.5 * np.sum(d * d, axis=2)
    log_mu -= log_mu.max(axis=1, keepdims=True)
    mu = np.exp(log_mu)
    return mu / mu.sum(axis=1, keepdims=True)


def _local(x: np.ndarray, v_ref: float) -> np.ndarray:
    """Each point's consequent inputs [du, dl, v - v_ref, 1], shape (n, 4)."""
    return np.column_stack([x[:, 0], x[:, 1], x[:, 2] - v_ref, np.ones(len(x))])


def _weighted(w: np.ndarray, local: np.ndarray) -> np.ndarray:
    return (w[:, :, None] * local[:, None, :]).reshape(len(local), -1)


def regressors(x: np.ndarray, centres, widths, v_ref: float) -> np.ndarray:
    """Consequent regressors w_r * [du, dl, v - v_ref, 1], shape (n, rules * 4)."""
    return _weighted(firing(x[:, :2], centres, widths), _local(x, v_ref))


def _solve(phi: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Ridge least squares of the consequents; `y` may hold several outputs as columns."""
    n = phi.shape[1]
    a = np.vstack([phi, np.sqrt(_RIDGE) * np.eye(n)])
    b = np.concatenate([y, np.zeros((n,) + y.shape[1:])])
    return np.linalg.lstsq(a, b, rcond=None)[0]


def _jacobian(x, centres, widths, v_ref, y, scale, pull) -> np.ndarray:
    """Jacobian of the fit's residuals over (centres, log-widths), variable projection.

    Kaufman's form: the derivative of the prediction with the consequents held, projected
    off the span of the regressors (the consequents re-solved absorb the rest). Its
    gradient is the exact one at the solved consequents, and it is exact to rounding,
    where finite differences would amplify another CPU's rounding by ~1e8.
    """
    rules = len(centres)
    z = x[:, :2]
    w, local = firing(z, centres, widths), _local(x, v_ref)
    phi = _weighted(w, local)
    a = _solve(phi, y).reshape(rules, 4, -1)
    per_rule = np.einsum("nj,rjk->nrk", local, a)  # each rule's own prediction
    predicted = np.einsum("nr,nrk->nk", w, per_rule)
    d = (z[:, None, :] - centres[None]) / widths[None]  # (n, rules, 2)
    # d log(membership) / d centre and / d log-width; a rule's weight moves its own share
    # of the prediction towards its own consequent
    grads = np.concatenate([d / widths[None], d * d], axis=2).reshape(len(x), rules, 2, 2)
    moved = w[:, :, None] * (per_rule - predicted[:, None, :])  # (n, rules, k)
    # dy[n, k] / dtheta: theta ordered (centres rule-major, then log-widths rule-major)
    dy = np.einsum("nrpd,nrk->nkprd", grads, moved).reshape(len(x), y.shape[1], -1)
    flat = dy.reshape(len(x), -1)
    projected = flat - phi @ _solve(phi, flat)
    jac = (projected.reshape(len(x), y.shape[1], -1) / scale[None, :, None])
    jac = jac.reshape(len(x) * y.shape[1], -1)
    return np.vstack([jac, np.sqrt(pull * len(x) * y.shape[1]) * np.eye(jac.shape[1])])


def fuzzy_c_means(z: np.ndarray, rules: int, *, m: float = 2.0, seed: int = 0,
                  iterations: int = 200, tol: float = 1e-7):
    """Fuzzy c-means clustering: centres (rules, dims) and memberships (n, rules)."""
    rng = np.random.default_rng(seed)
    u = rng.dirichlet(np.ones(rules), size=len(z))
    centres = np.zeros((rules, z.shape[1]))
    for _ in range(iterations):
        um = u ** m
        centres = (um.T @ z) / um.sum(axis=0)[:, None]
        dist = np.linalg.norm(z[:, None, :] - centres[None], axis=2) + 1e-12
        inv = dist ** (-2.0 / (m - 1.0))
        u_new = inv / inv.sum(axis=1, keepdims=True)
        if np.max(np.abs(u_new - u)) < tol:
            u = u_new
            break
        u = u_new
    return centres, u


@dataclass(frozen=True)
class TakagiSugenoModel(UnitModel):
    """First-order Takagi-Sugeno model (duty_upper, duty_lower, voltage) -> outputs.

    Attributes
    ----------
    centres, widths : ndarray, shape (rules, 2)
        Gaussian membership centres and standard deviations on (duty_upper, duty_lower).
    voltage_ref_v : float
        Voltage the consequents are centred on.
    consequents : dict of str -> ndarray, shape (rules, 4)
        Per output, each rule's coefficients of (duty_upper, duty_lower, v - v_ref, 1).
    """

    centres: np.ndarray | None = None
    widths: np.ndarray | None = None
    voltage_ref_v: float = 0.0
    consequents: dict[str, np.ndarray] | None = None

    family = "takagi-sugeno"

    def _parameters(self) -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray]]:
        """(centres, widths, consequents); None is only the dataclass default: a bug."""
        if self.centres is None or self.widths is None or self.consequents is None:
            raise ValueError("TakagiSugenoModel built without centres, widths or consequents")
        return self.centres, self.widths, self.consequents

    @property
    def rules(self) -> int:
        """Number of fuzzy rules."""
        return len(self._parameters()[0])

    @property
    def outputs(self) -> tuple[str, ...]:
        return tuple(self._parameters()[2])

    def _evaluate(self, x: np.ndarray, output: str) -> np.ndarray:
        centres, widths, consequents = self._parameters()
        if output not in consequents:
            raise KeyError(f"this model has no {output} (fitted: {', '.join(self.outputs)})")
        x = np.atleast_2d(np.asarray(x, dtype=float))
        phi = regressors(x, centres, widths, self.voltage_ref_v)
        return phi @ consequents[output].ravel()

    def to_dict(self) -> dict[str, Any]:
        centres, widths, consequents = self._parameters()
        return {"centres": centres.tolist(), "widths": widths.tolist(),
                "voltage_ref_v": self.voltage_ref_v,
                "consequents": {k: v.tolist() for k, v in consequents.items()}}

    @classmethod
    def from_dict(cls, kind, validity, report, d: dict[str, Any]) -> TakagiSugenoModel:
        centres = np.asarray(d["centres"], dtype=float).reshape(-1, 2)
        r = len(centres)
        return cls(kind, validity, report, centres,
                   np.asarray(d["widths"], dtype=float).reshape(r, 2),
                   float(d["voltage_ref_v"]),
                   {k: np.asarray(v, dtype=float).reshape(r, 4)
                    for k, v in d["consequents"].items()})

    @classmethod
    def fit(cls, x: np.ndarray, outputs: dict[str, np.ndarray], validity, *, rules: int = 6,
            seed: int = 0, voltage_order: int = 1) -> TakagiSugenoModel:
        """Fit centres, widths and consequents to bench points.

        Parameters
        ----------
        x : ndarray, shape (n, 3)
            (duty_upper, duty_lower, voltage) of every point.
        outputs : dict of str -> ndarray
            Measured outputs; their residuals are weighed by each output's spread so thrust
            and torque count alike.
        rules : int
            Number of fuzzy rules (clusters).
        seed : int
            Seed of the fuzzy c-means start; the fit is deterministic given it.
        voltage_order : {0, 1}
            1: every consequent has a voltage slope; 0 (data at one battery voltage): none,
            the voltage slopes are held at zero (the sag within one run cannot identify
            them).
        """
        if voltage_order not in (0, 1):
            raise ValueError(f"voltage_order must be 0 or 1, got {voltage_order}")
        z = x[:, :2]
        v_ref = float(np.mean(x[:, 2]))
        if voltage_order == 0:
            x = x.copy()
            x[:, 2] = v_ref  # the voltage regressor vanishes: its ridge solution is 0
        centres0, u = fuzzy_c_means(z, rules, seed=seed)
        um = u ** 2
        spread = np.sqrt((um[:, :, None] * (z[:, None, :] - centres0[None]) ** 2).sum(0)
                         / um.sum(0)[:, None])
        widths0 = np.maximum(spread, 0.05)
        names = list(outputs)
        y_all = np.column_stack([outputs[k] for k in names])
        scale = np.maximum(np.std(y_all, axis=0), 1e-12)

        def unpack(theta):
            return (theta[: rules * 2].reshape(rules, 2),
                    np.exp(theta[rules * 2:]).reshape(rules, 2))

        def residual(theta, pull):
            c, w = unpack(theta)
            phi = regressors(x, c, w, v_ref)
            fit_r = ((phi @ _solve(phi, y_all) - y_all) / scale).ravel()
            return np.concatenate([fit_r, np.sqrt(pull * fit_r.size) * (theta - theta0)])

        def jacobian(theta, pull):
            c, w = unpack(theta)
            return _jacobian(x, c, w, v_ref, y_all, scale, pull)

        lo_z, hi_z = z.min(axis=0), z.max(axis=0)
        span = np.maximum(hi_z - lo_z, 1e-3)
        theta0 = np.concatenate([centres0.ravel(), np.log(widths0).ravel()])
        lower = np.concatenate([np.tile(lo_z - 0.1 * span, rules),
                                np.full(rules * 2, np.log(0.02))])
        upper = np.concatenate([np.tile(hi_z + 0.1 * span, rules),
                                np.full(rules * 2, np.log(2.0))])
        theta0 = np.clip(theta0, lower + 1e-9, upper - 1e-9)
        from scipy.optimize import least_squares  # deferred: loading a model needs no fit

        theta = least_squares(residual, theta0, jac=jacobian, bounds=(lower, upper),
                              args=(MEMBERSHIP_PULL,), x_scale="jac", ftol=1e-12, xtol=1e-12,
                              gtol=1e-10, max_nfev=_SOLVER_EVALUATIONS).x
        c, w = unpack(theta)
        phi = regressors(x, c, w, v_ref)
        a = _solve(phi, y_all)
        if voltage_order == 0:
            a[2::4] = 0.0  # the ridge left them at rounding level: exactly none
        consequents = {k: a[:, i].reshape(rules, 4) for i, k in enumerate(names)}
        return cls("coaxial", validity, {}, c, w, v_ref, consequents)
