"""
The Preisach surface's interpolation error between the nodes of a 3 degC FORC grid.

How far between the nodes of a 3 degC FORC grid the Preisach model's surface interpolation is
off.

    ./tentacle exec python benchmarks/forc_interpolation.py [--grid-step 3] [--histories 20]
[--json]

The exact reference is a hysteron grid: relays (alpha, beta) every ``spacing`` K over the thesis's
25..64 degC range, each weighted by a density mu(alpha, beta) times its cell's area. The model gets
that reference's FORC values F(t_i, t_j) at the 3 degC nodes only (exact, as an ideal FORC
experiment would measure them) and predicts random histories whose reversals fall anywhere;
the table is the worst |model - reference| over all samples, in % of the stroke.

Densities: the tests' smooth Gaussian; one as wide as the Flexinol wire in the project's real data
(10-90 % of its heating branch spans about 30 K); NiTi-like ridges along the diagonal (a
transformation spread ``s_mean`` K and a spread of hysteresis widths ``s_width`` K around 15 K)
down to ones narrower than the grid step (for those, ``--grid-step 1.5`` shows what a finer
FORC grid, ``identify --grid-step``, buys). A relay grid is a staircase: between its relays no
continuous interpolation can be nearer than about half a relay's jump, so the coarse (0.25 K)
reference carries its own quantisation, and the fine one (0.05 K) measures the interpolation.

Issue 20's bar: <= 1 % off the exact grid on a 3 degC grid, grid-aligned histories exact (the
tests: test_hysteresis.py), update and inverse speed kept (benchmarks/preisach_speed.py).
"""

from __future__ import annotations

import argparse
import json

import numpy as np

from tentacle_model.forc_surface import INTERPOLATIONS
from tentacle_model.hysteresis import PreisachModel

LOW_C, HIGH_C = 25.0, 64.0
BAR_PCT = 1.0
SPACINGS_K = (0.25, 0.05)


def ridge(mean_c: float, s_mean: float, width_k: float, s_width: float):
    """Return a density concentrated at alpha + beta = 2 mean_c and alpha - beta = width_k."""
    return lambda a, b: np.exp(-((a + b) / 2 - mean_c) ** 2 / (2 * s_mean ** 2)
                               - ((a - b) - width_k) ** 2 / (2 * s_width ** 2))


DENSITIES = {
    "smooth Gaussian (the tests')": lambda a,
    b: np.exp(-((a - 44.0) ** 2 + (b - 36.0) ** 2) / 60.0),
    "Flexinol-wide (s 12 K / 8 K)": ridge(44.0, 12.0, 15.0, 8.0),
    "NiTi ridge (s 6 K / 5 K)": ridge(44.0, 6.0, 15.0, 5.0),
    "NiTi ridge (s 4 K / 3 K)": ridge(44.0, 4.0, 15.0, 3.0),
    "NiTi ridge (s 3 K / 3 K)": ridge(44.0, 3.0, 15.0, 3.0),
    "narrower than the grid (s 3 K / 2 K)": ridge(44.0, 3.0, 15.0, 2.0),
}


class RelayGrid:
    """The exact reference: weighted relays at cell centres every ``spacing_k`` K."""

    def __init__(self, density, spacing_k: float):
        centres = np.arange(LOW_C + spacing_k / 2, HIGH_C, spacing_k)
        alpha, beta = np.meshgrid(centres, centres, indexing="ij")
        keep = alpha > beta
        self.alpha, self.beta = alpha[keep], beta[keep]
        self.weight = density(self.alpha, self.beta) * spacing_k ** 2

    def forc(self, nodes: np.ndarray) -> np.ndarray:
        """F(t_i, t_j): the weight of the relays with t_j <= beta < alpha <= t_i."""
        n = nodes.size
        forc = np.full((n, n), np.nan)
        for i in range(n):
            inside = self.alpha <= nodes[i]
            for j in range(i + 1):
                forc[i, j] = float(self.weight[inside & (self.beta >= nodes[j])].sum())
        return forc

    def run(self, history: np.ndarray) -> np.ndarray:
        """Strain along ``history`` from all relays off (saturated martensite)."""
        on = np.zeros(self.weight.size, dtype=bool)
        out = np.empty(history.size)
        for k, temperature in enumerate(history):
            on |= temperature >= self.alpha
            on &= ~(temperature <= self.beta)
            out[k] = self.weight[on].sum()
        return out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument("--grid-step", type=float, default=3.0,
                        help="FORC grid step, K (divides 39 K)")
    parser.add_argument("--histories", type=int, default=20,
                        help="random histories per density (60 samples each)")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    nodes = np.linspace(LOW_C, HIGH_C, int(round((HIGH_C - LOW_C) / args.grid_step)) + 1)
    rng = np.random.default_rng(1)
    histories = [np.concatenate([[20.0],
                                 rng.uniform(LOW_C, HIGH_C, 60)]) for _ in range(args.histories)]
    table = {}
    for name, density in DENSITIES.items():
        table[name] = {}
        for spacing in SPACINGS_K:
            reference = RelayGrid(density, spacing)
            forc = reference.forc(nodes)
            stroke = forc[-1, 0]
            exact = [reference.run(h) for h in histories]
            row = {}
            for interpolation in INTERPOLATIONS:
                model = PreisachModel.from_forc(nodes, nodes, forc, interpolation=interpolation)
                worst = 0.0
                for history, truth in zip(histories, exact):
                    model.reset(float(history[0]))
                    worst = max(worst, float(np.max(np.abs(model.predict(history) - truth))))
                row[interpolation] = round(100.0 * worst / stroke, 3)
            table[name][f"{spacing:g}"] = row
    if args.json:
        print(json.dumps({"grid_step_c": args.grid_step, "bar_pct": BAR_PCT, "worst_pct": table}))
        return 0
    print(f"worst off-grid error on a {args.grid_step:g} degC grid ({LOW_C:g}..{HIGH_C:g}), % of "
          "the stroke, "
          f"{args.histories} random histories; reference: relays every 0.25 K | 0.05 K")
    print(f"  {'density':<38}" + "".join(f" {name:>15}" for name in INTERPOLATIONS)
          + "   bar (bicubic, 0.05 K)")
    for name, rows in table.items():
        cells = "".join(f" {rows['0.25'][i]:>6.2f} | {rows['0.05'][i]:<6.2f}"
                        for i in INTERPOLATIONS)
        verdict = "met" if rows["0.05"]["bicubic"] <= BAR_PCT else "missed"
        print(f"  {name:<38}{cells}   {verdict}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
