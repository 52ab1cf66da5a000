"""Which twin effects make the model-based FF miss the spec (the paper's failure).

Runs C1-C3 with the model-based FF alone on the default twin, then with one effect at a
time removed (set to the design model's value or switched off), and prints the window
RMS of Y_r - y_mot and the error spectrum's peak and share of energy in 0.5-1.2 kHz.

Run: python examples/twin_ablation.py
"""

from dataclasses import replace

import numpy as np

import ddff
from ddff.twin import GalvoTwin, TwinParams

DT = 20e-6
model = ddff.ModalPlant().discretize(DT)
C = ddff.default_feedback(DT)
design = ddff.ModalPlant()
base = TwinParams()

variants = {
    "default twin": base,
    "no amplifier lag": replace(base, amp_bandwidth_hz=None),
    "dead time = model (L - ZOH/2 - lag)": replace(base, dead_time_s=design.dead_time_s - DT / 2),
    "no gain error": replace(base, ksa_nm_per_v=design.ksa_nm_per_v, inertia_kgm2=design.inertia_kgm2),
    "modes = model": replace(base, modes=design.modes),
    "no friction": replace(base, coulomb_friction_nm=0.0, viscous_friction_nms_per_rad=0.0),
    "no noise/quantization": replace(base, encoder_noise_rms_rad=0.0, mirror_noise_rms_rad=0.0,
                                     encoder_resolution_rad=0.0),
}


def spectrum_stats(e: np.ndarray) -> tuple[float, float]:
    n = 8192
    spec = np.abs(np.fft.rfft(e - e[-1], n)) ** 2
    f = np.fft.rfftfreq(n, DT)
    keep = f >= 100.0
    peak = f[keep][np.argmax(spec[keep])]
    band = (f >= 500) & (f <= 1200)
    return float(peak), float(spec[band].sum() / spec[keep].sum())


print(f"{'variant':38s} " + "  ".join(f"{c:>26s}" for c in ("C1", "C2", "C3")))
print(f"{'':38s} " + "  ".join(f"{'RMS urad / peak Hz / band':>26s}" for _ in range(3)))
for label, params in variants.items():
    twin = GalvoTwin(params, dt=DT)
    cells = []
    for name in ("C1", "C2", "C3"):
        cond = ddff.CONDITIONS[name]
        ff = cond.design_ff(model, horizon=cond.window[1] + 1)
        run = ddff.simulate_loop(twin, C, u_mff=ff.u_mff, r=ff.r, r_prime=ff.r_prime, rng=0)
        m = cond.evaluate(run.y_mot)
        peak, share = spectrum_stats(run.e_mot)
        flag = "" if m.meets_spec else "*"
        cells.append(f"{m.rms_rad * 1e6:6.2f}{flag:1s} / {peak:5.0f} / {share:4.0%}")
    print(f"{label:38s} " + "  ".join(f"{c:>26s}" for c in cells))
print("* = leaves the +-13.2 urad band after the target settling time")
