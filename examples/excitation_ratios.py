"""Per-seed and over-seed held-out ratios of the default and designed excitations (issue 16),
from the JSON that ``adaptkin accuracy --excitations default,designed --json F`` writes.

For each case: the online estimate's held-out RMS at the end of each seeded run [mm] and the time
after which it stays within 0.1 mm [s], per excitation; the ratio default / designed per seed;
the RMS over seeds of each and their ratio, with a bootstrap 95 % interval over the seeds
(10 000 resamples, seed 0). Run: ``python examples/excitation_ratios.py excitation-10.json``.
"""

from __future__ import annotations

import argparse
import json

import numpy as np

parser = argparse.ArgumentParser()
parser.add_argument("json", help="adaptkin accuracy --json output")
args = parser.parse_args()

runs = json.load(open(args.json, encoding="utf-8"))["runs"]
for case in sorted({r["case"] for r in runs}):
    by_seed: dict[int, dict[str, dict]] = {}
    for r in runs:
        if r["case"] == case:
            by_seed.setdefault(r["seed"], {})[r["excitation"]] = r
    seeds = [s for s in sorted(by_seed) if {"default", "designed"} <= set(by_seed[s])]
    default = np.array([by_seed[s]["default"]["heldout_rms_online_mm"] for s in seeds])
    designed = np.array([by_seed[s]["designed"]["heldout_rms_online_mm"] for s in seeds])
    for s, a, b in zip(seeds, default, designed, strict=True):
        ta = by_seed[s]["default"]["time_within_0.1mm_s"]
        tb = by_seed[s]["designed"]["time_within_0.1mm_s"]
        print(f"{case} seed {s}: default {a:.4g} mm / {ta:.2f} s, designed {b:.4g} mm / "
              f"{tb:.2f} s, ratio {a / b:.2f}")  # fmt: skip

    def rms(v: np.ndarray) -> float:
        return float(np.sqrt(np.mean(v**2)))

    rng = np.random.default_rng(0)
    picks = rng.integers(0, len(seeds), (10_000, len(seeds)))
    boot = [rms(default[i]) / rms(designed[i]) for i in picks]
    low, high = np.percentile(boot, [2.5, 97.5])
    ratios = default / designed
    print(f"{case}: {len(seeds)} seeds, RMS default {rms(default):.4g} mm, designed "
          f"{rms(designed):.4g} mm, ratio {rms(default) / rms(designed):.2f} (bootstrap 95 % "
          f"{low:.2f}-{high:.2f}); per seed >= 1.5 on {int(np.sum(ratios >= 1.5))} of "
          f"{len(seeds)}")  # fmt: skip
