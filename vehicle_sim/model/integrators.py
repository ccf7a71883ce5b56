"""Fixed-step explicit integrators for the vehicle state, ``x' = f(x)``.

The paper (section 3) rules out implicit and variable-step methods for a real-time
plant and compares Euler, AB2 and AB3, with an Adams-Moulton predictor-corrector
(PECE) as the accuracy reference. RK4 is offered as the common single-step
alternative.

Every method works "first same as last": the derivative at the new state is
evaluated once at the end of a step and reused as the first evaluation of the
next one, so Euler and the Adams-Bashforth methods cost one evaluation of ``f``
per step, AM-PECE two and RK4 four. Multistep methods start with RK4 steps so the
start-up does not spoil their order.

``f(x, out)`` writes the derivative into ``out``; ``post(x)`` projects the state
after each step (quaternion normalisation). Real-axis stability limits of
``h*lambda``: Euler -2, AB2 -1, AB3 -6/11, RK4 -2.785, AM-PECE(3) about -1.3.
"""

from __future__ import annotations

import numpy as np

# Adams-Bashforth coefficients, newest derivative first.
AB_COEFFICIENTS = _AB = {
    1: np.array([1.0]),
    2: np.array([3.0, -1.0]) / 2.0,
    3: np.array([23.0, -16.0, 5.0]) / 12.0,
}
# 3-step Adams-Moulton (order 4): f_{n+1}, f_n, f_{n-1}, f_{n-2}.
AM3_COEFFICIENTS = _AM3 = np.array([9.0, 19.0, -5.0, 1.0]) / 24.0


class Integrator:
    """Base class: owns the derivative history and the work buffers."""

    name = ""
    evaluations_per_step = 1
    history_length = 1

    def __init__(self, f, post, n: int, h: float):
        self.f = f
        self.post = post
        self.h = float(h)
        self.n = n
        self.hist = np.zeros((max(self.history_length, 1), n))  # hist[0] = f(x_n)
        self.count = 0  # valid history entries
        self._k = np.zeros((4, n))
        self._xs = np.zeros(n)
        self._x0 = np.zeros(n)

    def start(self, x: np.ndarray) -> None:
        """Forget the history and evaluate f at the current state."""
        self.count = 0
        self.f(x, self.hist[0])
        self.count = 1

    def refresh(self, x: np.ndarray) -> None:
        """Re-evaluate f(x_n) in place (inputs changed since it was computed)."""
        self.f(x, self.hist[0])

    def _push(self, x: np.ndarray) -> None:
        # shift history and evaluate f at the new state into slot 0
        hist = self.hist
        for i in range(hist.shape[0] - 1, 0, -1):
            hist[i] = hist[i - 1]
        self.f(x, hist[0])
        self.count = min(self.count + 1, self.hist.shape[0])

    def _rk4(self, x: np.ndarray) -> None:
        h, k, xs = self.h, self._k, self._xs
        k[0] = self.hist[0]
        np.multiply(k[0], 0.5 * h, out=xs); xs += x
        self.f(xs, k[1])
        np.multiply(k[1], 0.5 * h, out=xs); xs += x
        self.f(xs, k[2])
        np.multiply(k[2], h, out=xs); xs += x
        self.f(xs, k[3])
        x += (h / 6.0) * (k[0] + 2.0 * k[1] + 2.0 * k[2] + k[3])
        self.post(x)

    def step(self, x: np.ndarray) -> None:  # pragma: no cover - abstract
        raise NotImplementedError


class RK4(Integrator):
    name = "rk4"
    evaluations_per_step = 4

    def step(self, x):
        self._rk4(x)
        self._push(x)


class AdamsBashforth(Integrator):
    order = 2

    def __init__(self, f, post, n, h):
        self.history_length = self.order
        super().__init__(f, post, n, h)
        self._coef = _AB[self.order]
        self._hcoef = self.h * self._coef

    def step(self, x):
        if self.count < self.order:  # start-up with RK4
            self._rk4(x)
        else:
            np.dot(self._hcoef, self.hist, out=self._xs)
            x += self._xs
            self.post(x)
        self._push(x)


class Euler(AdamsBashforth):
    """Explicit Euler = Adams-Bashforth of order 1 (one history entry, no start-up)."""

    name = "euler"
    order = 1


class AB2(AdamsBashforth):
    name = "ab2"
    order = 2


class AB3(AdamsBashforth):
    name = "ab3"
    order = 3


class AMPECE(Integrator):
    """AB3 predictor, 3-step Adams-Moulton corrector (order 4), PECE."""

    name = "am-pece"
    evaluations_per_step = 2
    history_length = 3

    def __init__(self, f, post, n, h):
        super().__init__(f, post, n, h)
        self._fp = np.zeros(n)

    def step(self, x):
        if self.count < 3:
            self._rk4(x)
            self._push(x)
            return
        h, hist = self.h, self.hist
        self._x0[:] = x
        x += h * (_AB[3] @ hist)          # P
        self.post(x)
        self.f(x, self._fp)               # E
        x[:] = self._x0                   # C
        x += h * (_AM3[0] * self._fp + _AM3[1:] @ hist)
        self.post(x)
        self._push(x)                     # E


INTEGRATORS = {cls.name: cls for cls in (Euler, AB2, AB3, RK4, AMPECE)}
#: order of accuracy of each method (for the convergence tests)
ORDERS = {"euler": 1, "ab2": 2, "ab3": 3, "rk4": 4, "am-pece": 4}


def check_method(name: str, h: float) -> None:
    """ValueError unless ``name`` is an integrator and h a positive finite step."""
    if name not in INTEGRATORS:
        raise ValueError(f"unknown integrator {name!r}; choose one of {sorted(INTEGRATORS)}")
    if not (np.isfinite(h) and h > 0.0):
        raise ValueError(f"step must be a positive finite number of seconds, got {h!r}")


def make_integrator(name: str, f, post, n: int, h: float) -> Integrator:
    check_method(name, h)
    return INTEGRATORS[name](f, post, n, h)
