"""Plot Y_r - y_mot of several run files (CSV/NPZ/MAT) against the settling band.

Run: python examples/plot_runs.py OUT.png STROKE_RAD TARGET_SAMPLES run0.csv run1.csv ...
"""

import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import ddff  # noqa: E402

out, stroke, target, *files = sys.argv[1:]
stroke, target = float(stroke), int(target)
fig, ax = plt.subplots(figsize=(7, 3.6))
for f in files:
    run = ddff.load_run(f)
    t = np.arange(run.n_samples) * run.dt * 1e3
    n = min(run.n_samples, target + 140)
    rms = ddff.window_rms(stroke - run["y_mot"], (target, target + 100))
    ax.plot(t[:n], (stroke - run["y_mot"][:n]) * 1e6, label=f"{f}: window RMS {rms * 1e6:.3f} µrad")
ax.axhspan(-13.2, 13.2, color="tab:green", alpha=0.12, label="±13.2 µrad")
ax.axvline(target * run.dt * 1e3, color="red", ls=":", label="target settling time")
ax.set_ylim(-30, 30)
ax.set_xlabel("time [ms]")
ax.set_ylabel("Y_r − y_mot [µrad]")
ax.legend(fontsize=7)
ax.grid(alpha=0.3)
fig.tight_layout()
fig.savefig(out, dpi=110)
print(f"wrote {out}")
