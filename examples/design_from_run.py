"""Design the additive FF from one run and check it with a second run (condition C3).

Run: python examples/design_from_run.py
"""

import numpy as np

import ddff
from ddff.loop import simulate_loop
from ddff.twin import GalvoTwin

DT = 20e-6
model = ddff.ModalPlant().discretize(DT)  # P~ and P~' from Table II, eq. (1)
controller = ddff.default_feedback(DT)  # PID + two notches
print("feedback:", ddff.loop_margins(model, controller))

cond = ddff.CONDITIONS["C3"]  # 2 mrad in 0.72 ms
m_st, m_ed = cond.window
ff = cond.design_ff(model, horizon=m_ed + 61)  # deadbeat u_mff, r, r'
twin = GalvoTwin(dt=DT)  # stands in for the real scanner

run0 = simulate_loop(twin, controller, u_mff=ff.u_mff, r=ff.r, r_prime=ff.r_prime, rng=0)
design = ddff.design_additive_ff(
    ff.r, run0.y_mot, model=model, controller=controller, window=cond.window, order=7
)
print(design)

run1 = simulate_loop(twin, controller, u_mff=ff.u_mff, r=ff.r, r_prime=ff.r_prime, fa=design.tf(), rng=1)
for label, run in (("without F_a", run0), ("with F_a   ", run1)):
    print(label, "motor:", cond.evaluate(run.y_mot).summary())
    print(label, "mirror:", cond.evaluate(run.y_mir).summary())
print(
    "peak |u_aff| =",
    f"{np.max(np.abs(run1.u_aff)):.3f} V;",
    "FIR taps:",
    np.array2string(design.rho, precision=4),
)
