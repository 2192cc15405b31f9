"""Make the README's gear-design figures, docs/design_*.png (about 3 minutes on 2 cores).

    .venv/bin/python examples/design_figures.py

The same figures come from ``gearpipe design relief|bifurcation|modes|reliability --out FILE``.
"""
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import numpy as np  # noqa: E402
from scipy import stats  # noqa: E402

from gearpipe.design import (BacklashOscillator, bifurcation, dynamic_reliability, gear_train_model,  # noqa: E402
                             modal_sensitivity, natural_frequencies, optimise_relief, seed_pair, te_fluctuation,
                             transmission_error)
from gearpipe.design._plots import (plot_bifurcation, plot_reliability_history, plot_sensitivity,  # noqa: E402
                                    plot_transmission_error)

docs = Path(__file__).resolve().parents[1] / "docs"
pair = seed_pair()

opt = optimise_relief(pair, [7.62], random_state=0)
before, angle = transmission_error(pair, 7.62)
after, _ = transmission_error(pair, 7.62, relief=opt.relief)
parabolic, _ = transmission_error(pair, 7.62, relief=type(opt.relief).from_vector(opt.results["parabolic"].x))
fig = plot_transmission_error(angle, pair.z1, {"before relief": before, "after parabolic relief": parabolic,
                                               f"after {opt.kind} relief (best)": after},
                              title=f"Table 3 pair, 7.62 N m: peak-to-peak {te_fluctuation(before) * 1e6:.3f} um ->\n"
                                    f"{te_fluctuation(parabolic) * 1e6:.3f} um (parabolic), "
                                    f"{te_fluctuation(after) * 1e6:.3f} um ({opt.kind})")
fig.savefig(docs / "design_relief.png", dpi=70)

values = np.linspace(0.5, 1.85, 271)
points, lam = bifurcation(BacklashOscillator(), "frequency", values, n_transient=300, n_points=64,
                          steps_per_period=128, return_lyapunov=True)
plot_bifurcation(values, points, lam).savefig(docs / "design_bifurcation.png", dpi=70)

model = gear_train_model(pair)
plot_sensitivity(modal_sensitivity(model, relative=True), model.parameters,
                 natural_frequencies(model)).savefig(docs / "design_modes.png", dpi=70)

sigma = np.sqrt(np.log1p(0.1**2))
names = ["bearing_stiffness1", "bearing_stiffness2", "mesh_stiffness", "shaft_stiffness1"]
dists = {p: stats.lognorm(sigma, scale=model.values[p] * np.exp(-sigma**2 / 2)) for p in names}
res = dynamic_reliability(model, dists, [30.0, 30.0 / pair.ratio] + [30.0 * pair.z1 * h for h in (1, 2, 3)],
                          n=2300, random_state=0)
plot_reliability_history(res).savefig(docs / "design_reliability.png", dpi=70)
print(opt.table.to_string(index=False))
print(f"reliability {res.reliability:.4f} +- {res.standard_error:.4f}")
print(res.sensitivities.to_string(index=False))
