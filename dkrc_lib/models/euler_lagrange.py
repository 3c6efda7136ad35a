"""Euler-Lagrange models of the pendulum and their zero-order-hold discretisation.

Four linear models appear in the companion:

* the paper's first-order model (its eq. ODE) in ``x = [cos th, sin th, thdot]``,
  discretised by ZOH (its eq. zoh_mat) -- :func:`paper_ode`, :func:`pendulum_zoh`;
* the Jacobian of the same nonlinear first-order system at the upright position,
  which is the actual linearisation in those coordinates -- :func:`observation_jacobian`;
* the linearisation of Gymnasium's own discrete update in ``(th, thdot)`` at the
  upright position -- :func:`gym_linearization`;
* the ZOH of the Euler-Lagrange equation linearised at the upright position in
  ``(th, thdot)`` -- :func:`theta_zoh` (the model of the ``el-lqr`` controller).
"""

from __future__ import annotations

import math

import numpy as np

from ..envs import DT, G, L, M

__all__ = [
    "derive_equation_of_motion",
    "paper_ode",
    "observation_jacobian",
    "zoh",
    "pendulum_zoh",
    "gym_linearization",
    "theta_zoh",
]


def _check_positive(**values):
    for name, value in values.items():
        if not (isinstance(value, (int, float, np.floating)) and math.isfinite(value) and value > 0):
            raise ValueError(f"{name} must be a positive finite number, got {value!r}")


def derive_equation_of_motion() -> dict:
    """Derive the pendulum's equation of motion from its Lagrangian with sympy.

    The pendulum is a uniform rod of mass m and length l on a frictionless pivot,
    driven by a torque u; theta is measured from the upright position (the paper's
    convention), so the centre of mass is at height (l/2) cos(theta).

    Returns
    -------
    dict
        ``T`` (kinetic energy), ``V`` (potential energy), ``L`` (Lagrangian),
        ``euler_lagrange`` (the equation d/dt dL/dthdot - dL/dth = u, as an
        expression equal to zero) and ``thetaddot`` (solved for the acceleration).
        The symbols are available as ``symbols``: (t, g, m, l, u, theta(t)).
    """
    import sympy as sp  # here: the only sympy of the library, and a second of every kernel's start

    t, g, m, l, u = sp.symbols("t g m l u", real=True)
    theta = sp.Function("theta", real=True)(t)
    inertia = sp.Rational(1, 3) * m * l**2  # rod about its end
    T = sp.Rational(1, 2) * inertia * theta.diff(t) ** 2
    V = m * g * (l / 2) * sp.cos(theta)
    lagrangian = T - V
    el = sp.diff(lagrangian.diff(theta.diff(t)), t) - lagrangian.diff(theta) - u
    thetaddot = sp.solve(sp.Eq(el, 0), theta.diff(t, 2))[0]
    return {
        "T": T,
        "V": V,
        "L": lagrangian,
        "euler_lagrange": sp.simplify(el),
        "thetaddot": sp.simplify(thetaddot),
        "symbols": (t, g, m, l, u, theta),
    }


def paper_ode(g: float = G, m: float = M, l: float = L) -> tuple[np.ndarray, np.ndarray]:
    """The paper's continuous-time model (eq. ODE) in ``[cos th, sin th, thdot]``.

    ``d/dt x = Ac x + Bc u`` with ``Ac = [[0, -1, 0], [1, 0, 0], [0, 3g/(2l), 0]]`` and
    ``Bc = [0, 0, 3/(m l^2)]``, exactly as printed.
    """
    _check_positive(g=g, m=m, l=l)
    Ac = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 3 * g / (2 * l), 0.0]])
    Bc = np.array([[0.0], [0.0], [3.0 / (m * l**2)]])
    return Ac, Bc


def observation_jacobian(g: float = G, m: float = M, l: float = L) -> tuple[np.ndarray, np.ndarray]:
    """Jacobian at the upright position of the nonlinear system in ``[cos th, sin th, thdot]``.

    ``d/dt cos th = -sin th * thdot``, ``d/dt sin th = cos th * thdot``,
    ``d/dt thdot = 3g/(2l) sin th + 3/(m l^2) u``, linearised at ``(1, 0, 0)``.
    """
    _check_positive(g=g, m=m, l=l)
    Ac = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, 3 * g / (2 * l), 0.0]])
    Bc = np.array([[0.0], [0.0], [3.0 / (m * l**2)]])
    return Ac, Bc


def zoh(Ac, Bc, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Zero-order-hold discretisation with python-control (``c2d(..., 'zoh')``)."""
    import control as ct  # here: python-control loads SciPy's signal and stats modules (seconds)

    _check_positive(dt=dt)
    Ac, Bc = np.atleast_2d(Ac), np.atleast_2d(Bc)
    n = Ac.shape[0]
    sys = ct.ss(Ac, Bc, np.eye(n), np.zeros((n, Bc.shape[1])))
    sysd = ct.c2d(sys, dt, "zoh")
    return np.asarray(sysd.A), np.asarray(sysd.B)


def pendulum_zoh(dt: float = DT, g: float = G, m: float = M, l: float = L) -> tuple[np.ndarray, np.ndarray]:
    """The paper's eq. ODE discretised by zero-order hold: ``(A_d, B_d)`` of eq. zoh_mat.

    Notes
    -----
    ``A_d = expm(Ac dt)`` and ``B_d = int_0^dt expm(Ac s) ds Bc``, computed by
    python-control's ``c2d``.
    """
    _check_positive(dt=dt, g=g, m=m, l=l)
    return zoh(*paper_ode(g, m, l), dt)


def gym_linearization(dt: float = DT, g: float = G, m: float = M, l: float = L) -> tuple[np.ndarray, np.ndarray]:
    """Jacobian of Gymnasium's discrete update in ``(th, thdot)`` at the upright position.

    From ``thdot' = thdot + (3g/(2l) sin th + 3/(m l^2) u) dt`` and ``th' = th + thdot' dt``
    (no clipping is active near the upright position)::

        A = [[1 + a dt^2, dt], [a dt, 1]],   B = [[b dt^2], [b dt]],
        a = 3g/(2l),  b = 3/(m l^2).
    """
    _check_positive(dt=dt, g=g, m=m, l=l)
    a, b = 3 * g / (2 * l), 3.0 / (m * l**2)
    A = np.array([[1 + a * dt**2, dt], [a * dt, 1.0]])
    B = np.array([[b * dt**2], [b * dt]])
    return A, B


def theta_zoh(dt: float = DT, g: float = G, m: float = M, l: float = L) -> tuple[np.ndarray, np.ndarray]:
    """ZOH of the Euler-Lagrange equation linearised at the upright position, in ``(th, thdot)``.

    ``d/dt [th, thdot] = [[0, 1], [a, 0]] [th, thdot] + [0, b] u`` with ``a = 3g/(2l)``
    and ``b = 3/(m l^2)`` (eq. lagrange with ``sin th ~ th``), discretised by zero-order hold.
    """
    _check_positive(dt=dt, g=g, m=m, l=l)
    a, b = 3 * g / (2 * l), 3.0 / (m * l**2)
    return zoh(np.array([[0.0, 1.0], [a, 0.0]]), np.array([[0.0], [b]]), dt)
