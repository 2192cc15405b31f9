"""Make docs/stiffness_and_spectrum.png: mesh stiffness healthy vs cracked, and a spectrum.

    .venv/bin/python examples/readme_figure.py
"""
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from gearpipe.plots import plot_mesh_stiffness, plot_spectrum  # noqa: E402
from gearpipe.simulate import Case, GearPair, make_fault, simulate_gear_vibration  # noqa: E402

pair = GearPair()
crack = make_fault("crack", pair, 0.5)
fig, (a1, a2) = plt.subplots(2, 1, figsize=(8, 6.5))
plot_mesh_stiffness(pair, {f"root crack {crack.depth * 1e3:.2f} mm": crack,
                           "broken tooth": make_fault("chip", pair, 1.0)}, revolutions=0.25, ax=a1)
a1.set_title("Mesh stiffness, z 20/40, m 3 mm, b 23 mm (potential energy method)")
fs = 20480.0
res = simulate_gear_vibration(pair, [Case(speed=30.0, load=40.0), Case(speed=30.0, load=40.0, fault=crack)],
                              fs=fs, n_samples=8192)
plot_spectrum(res.acceleration, fs, labels=["healthy", "cracked"], orders_of=30.0 * pair.z1, max_freq=3000, ax=a2)
a2.set_title("Pinion bearing acceleration, 30 Hz input, 40 N m (6-DOF); grey: mesh harmonics")
fig.tight_layout()
out = Path(__file__).resolve().parents[1] / "docs" / "stiffness_and_spectrum.png"
fig.savefig(out, dpi=110)
print(f"wrote {out}")
