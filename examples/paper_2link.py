"""The paper's experiment (Sec. V) through the Python API: build, run, show.

Run: ``python examples/paper_2link.py`` (writes figures into ``out/paper_2link``).
"""

from pathlib import Path

import numpy as np

from adaptkin import paper_experiment
from adaptkin.views.plots import plot_run

experiment = paper_experiment(duration=20.0, rate=1000.0)  # build: an inspectable object
print("parameters:", experiment.parameters.names, "true:", experiment.phi_true)

result = experiment.run()  # run

out = Path("out/paper_2link")
result.save(out / "run.npz")
plot_run(result, out)  # show
error = np.abs(result.phi_error).max(axis=1)
print(f"max |phi error| at t = 2 s: {error[result.at(2.0)]:.2e} m, at 20 s: {error[-1]:.2e} m")
print(f"|e| max from t = 6 s: {result.error_norm[result.at(6.0) :].max():.2e} m")
