"""Independent reference simulations for the tests (python-control, dense lifted matrices)."""

from __future__ import annotations

import control
import numpy as np

from ddff import DiscreteTF


def smooth_move(
    n_move: int, n_total: int, dt: float, stroke: float = 1e-3, gain: float = 1851.85
) -> np.ndarray:
    """A finite u_mff: acceleration pulse of a cosine-jerk S-curve that ends at rest."""
    t = np.arange(n_total, dtype=float)
    u = np.zeros(n_total)
    k = t < n_move
    # accel profile a(t) = sin(2 pi t / n_move) shaped, zero mean -> ends with zero velocity
    u[k] = np.sin(2 * np.pi * t[k] / n_move) * (1 - np.cos(2 * np.pi * t[k] / n_move))
    peak_acc = stroke / (0.1 * (n_move * dt) ** 2)
    return u * peak_acc / gain


def simulate_linear_loop(p_true, c: DiscreteTF, model, u_mff, fa: DiscreteTF | None = None):
    """y_mot of Fig. 3 for a linear plant, computed with python-control's forced_response.

    Returns (r, r_prime, y).
    """
    dt = c.dt
    t = np.arange(len(u_mff)) * dt
    pf = model.full.to_control()
    pn = model.delay_free.to_control()
    r = control.forced_response(pf, t, u_mff).outputs
    rp = control.forced_response(pn, t, u_mff).outputs
    u_ff = np.asarray(u_mff, float).copy()
    if fa is not None:
        u_ff = u_ff + control.forced_response(fa.to_control(), t, rp).outputs
    P = p_true.to_control() if hasattr(p_true, "to_control") else p_true
    C = c.to_control()
    y = control.forced_response(control.feedback(P * C, 1), t, r).outputs
    y = y + control.forced_response(control.feedback(P, C), t, u_ff).outputs
    return r, rp, y


def lifted(sys: DiscreteTF, n: int) -> np.ndarray:
    """Dense lower-triangular Toeplitz matrix of eq. (5) from the impulse response."""
    h = sys.impulse(n)
    m = np.zeros((n, n))
    for i in range(n):
        m[i:, i] = h[: n - i]
    return m


class _MPFilter:
    """Direct-form difference equation in mpmath arithmetic (exact copies of the coefficients)."""

    def __init__(self, sys: DiscreteTF):
        import mpmath

        self.b = [mpmath.mpf(float(v)) for v in sys.num]
        self.a = [mpmath.mpf(float(v)) for v in sys.den]
        self.x: list = []
        self.y: list = []

    def direct(self) -> object:
        """Contribution of past inputs/outputs to the next output (without b0 * x(t))."""
        import mpmath

        acc = mpmath.mpf(0)
        for k in range(1, len(self.b)):
            if k <= len(self.x):
                acc += self.b[k] * self.x[-k]
        for k in range(1, len(self.a)):
            if k <= len(self.y):
                acc -= self.a[k] * self.y[-k]
        return acc

    def step(self, x) -> object:
        y = self.direct() + self.b[0] * x
        self.x.append(x)
        self.y.append(y)
        return y


def simulate_loop_mp(
    p_true: DiscreteTF, c: DiscreteTF, model, u_mff, fa: DiscreteTF | None = None, dps: int = 60
):
    """Fig. 3 loop in mpmath with `dps` digits: the reference for exactness tests.

    The plant must be strictly proper (its b0 = 0), so the loop has no algebraic loop.
    Returns (r, r_prime, y) as float arrays.
    """
    import mpmath

    mpmath.mp.dps = dps
    assert p_true.num[0] == 0.0
    pf, pn, cc, pp = _MPFilter(model.full), _MPFilter(model.delay_free), _MPFilter(c), _MPFilter(p_true)
    ff = _MPFilter(fa) if fa is not None else None
    rs, rps, ys = [], [], []
    for t in range(len(u_mff)):
        um = mpmath.mpf(float(u_mff[t]))
        r = pf.step(um)
        rp = pn.step(um)
        # plant output at t depends only on past inputs (strictly proper)
        y = pp.direct()
        e = r - y
        u = cc.step(e) + um + (ff.step(rp) if ff is not None else 0)
        pp.x.append(u)
        pp.y.append(y)
        rs.append(r)
        rps.append(rp)
        ys.append(y)
    f = lambda v: np.array([float(x) for x in v])  # noqa: E731
    return f(rs), f(rps), f(ys)


def y_s_mp(model, c: DiscreteTF, y0, fa0: DiscreteTF | None = None, dps: int = 60) -> np.ndarray:
    """y_S = P~' (I + C P~ + F_a0 P~')^{-1} y0 of eq. (10) in mpmath, by running the loop
    v = y0 - C P~ v - F_a0 P~' v sample by sample (blocks as difference equations)."""
    import mpmath

    mpmath.mp.dps = dps
    pf, pn, cc = _MPFilter(model.full), _MPFilter(model.delay_free), _MPFilter(c)
    ff = _MPFilter(fa0) if fa0 is not None else None
    # v(t) appears on both sides through the direct terms: solve the scalar equation
    b_loop = cc.b[0] * pf.b[0] + (ff.b[0] * pn.b[0] if ff is not None else 0)
    out = []
    for t in range(len(y0)):
        # v = y0 - [cc.direct + cc.b0 * (pf.direct + pf.b0 v)] - [ff.direct + ff.b0 (pn.direct + pn.b0 v)]
        pfd, pnd, ccd = pf.direct(), pn.direct(), cc.direct()
        rhs = mpmath.mpf(float(y0[t])) - ccd - cc.b[0] * pfd
        if ff is not None:
            rhs -= ff.direct() + ff.b[0] * pnd
        v = rhs / (1 + b_loop)
        w_pf = pf.step(v)
        w_pn = pn.step(v)
        cc.step(w_pf)
        if ff is not None:
            ff.step(w_pn)
        out.append(w_pn)
    return np.array([float(x) for x in out])


# The shared exactness test bench: design model, default feedback, a "true" plant 2-5 %
# off the model in every parameter (integer+thiran: strictly proper), a 24-sample move.
def _bench():
    from ddff import ModalPlant, Mode
    from ddff.feedback import default_feedback

    dt = 20e-6
    true = ModalPlant(
        ksa_nm_per_v=3e-3 * 1.03,
        dead_time_s=29.49e-6 * 1.04,
        modes=(Mode(2925 * 1.02, 6.77e-3 * 1.05, 0.40 * 0.96), Mode(6053 * 0.98, 8.23e-3 * 1.03, -1.54 * 1.03)),
    ).discretize(dt)
    return dt, (24, 124), ModalPlant().discretize(dt), default_feedback(dt), true, smooth_move(24, 200, dt)


DT, WINDOW, MODEL, C, TRUE, U_MFF = _bench()
