"""
Speed of PreisachModel.update / inverse against a transcription of the thesis's code.

    ./tentacle exec python benchmarks/preisach_speed.py

Bars: update <= 10 us, inverse <= 100 us per call on the 14-node grid with
~10 stored extrema, and >= 20x the thesis's Algorithm 1 (update) + Appendix B
(bisection inverse), transcribed below as literally as Python allows and run on the
same surface in the same process.
"""

from __future__ import annotations

import time

import numpy as np

from tentacle_model.forc_surface import forc_from_density
from tentacle_model.hysteresis import PreisachModel

NODES = np.arange(25.0, 64.0 + 1e-9, 3.0)
FORC = forc_from_density(NODES, lambda a,
                         b: 0.004 * np.exp(-((a - 44.0) ** 2 + (b - 36.0) ** 2) / 60.0))


# --- the thesis, transcribed (Alg. 1 and Appendix B), with eq. 3.1 bilinear F -------------------
def thesis_F(alpha, beta):
    """Eq. 3.1 on the grid (the thesis's FORC lookup)."""
    if alpha <= beta:
        return 0.0
    i = min(max(int((alpha - NODES[0]) // 3.0), 0), len(NODES) - 2)
    j = min(max(int((beta - NODES[0]) // 3.0), 0), len(NODES) - 2)
    x = (alpha - NODES[i]) / 3.0
    y = (beta - NODES[j]) / 3.0
    f00, f10 = FORC[i, j], FORC[i + 1, j]
    f01 = FORC[i, j + 1] if j + 1 <= i else 0.0
    f11 = FORC[i + 1, j + 1]
    return f00 * (1 - x) * (1 - y) + f10 * x * (1 - y) + f01 * (1 - x) * y + f11 * x * y


def thesis_update(T, T_previous, alphas, betas):
    sign = 1 if T >= T_previous else -1
    if sign == 1:
        alphas[:] = [a for a in alphas if a >= T]
        alphas.append(T)
    else:
        betas[:] = [b for b in betas if b <= T]
        betas.append(T)
    eps = 0.0
    n_max = len(alphas)
    b = [NODES[0]] + betas
    # The pseudocode does not keep the two lists paired; indices past the end are skipped.
    if sign == 1:
        for k in range(min(n_max - 1, len(b) - 1)):
            eps += thesis_F(alphas[k], b[k]) - thesis_F(alphas[k], b[k + 1])
        eps += thesis_F(alphas[n_max - 1], b[min(n_max - 1, len(b) - 1)])
    else:
        for k in range(min(n_max, len(b) - 1)):
            eps += thesis_F(alphas[k], b[k]) - thesis_F(alphas[k], b[k + 1])
    return eps, alphas, betas, T


def thesis_inverse(strain_ref, last_T, alphas, betas, cooling, max_iter=30, tol=0.01):
    def strain_at(T):
        a, b = alphas.copy(), betas.copy()
        return thesis_update(T, last_T, a, b)[0]

    def bisection(f, low, high, tolerance):
        f_low, f_high = f(low), f(high)
        if f_low * f_high > 0:
            return low if abs(f_low) <= abs(f_high) else high
        for _ in range(max_iter):
            if (high - low) / 2 < tolerance:
                return (low + high) / 2
            mid = (low + high) / 2
            if f(mid) == 0:
                return mid
            elif f(low) * f(mid) < 0:
                high = mid
            else:
                low = mid
        return (low + high) / 2

    return bisection(lambda T: strain_at(T) - strain_ref, 15, 65, tol)


def history(n=4000):
    """Return a damped oscillation that keeps ~10 extrema stored."""
    t = np.arange(n)
    phase = t % 200
    return (44.5 + 19.0 * np.exp(-phase / 60.0) * np.cos(phase * 0.2)).tolist()


def per_call(fn, calls):
    start = time.perf_counter()
    for c in calls:
        fn(c)
    return (time.perf_counter() - start) / len(calls) * 1e6


def timed(model: PreisachModel, temps: list[float],
          targets: list[float]) -> tuple[float, float, list[int]]:
    """(update us, inverse us, stored extrema along the history) for one model."""
    model.reset(25.0)
    update_us = per_call(model.update, temps)
    stored = []
    for t in temps[:400]:
        model.update(t)
        stored.append(len(model.extrema))
    return update_us, per_call(model.inverse, targets), stored


def main() -> None:
    temps = history()
    targets = np.linspace(0.05, 0.55, 400).tolist()
    # The hand-identified surface's default (bicubic) and a least-squares model's (density, the
    # interpolation identify's default method writes).
    density_update_us, density_inverse_us, _ = timed(
        PreisachModel.from_forc(NODES, NODES, FORC, interpolation="density"), temps, targets)
    update_us, inverse_us, stored = timed(PreisachModel.from_forc(NODES, NODES, FORC), temps,
                                          targets)

    state = {"T": 25.0, "alphas": [], "betas": []}

    def thesis_step(T):
        updated = thesis_update(T, state["T"], state["alphas"], state["betas"])
        _, state["alphas"], state["betas"], state["T"] = updated
    thesis_update_us = per_call(thesis_step, temps)
    thesis_inverse_us = per_call(lambda r: thesis_inverse(r, state["T"], state["alphas"],
                                                          state["betas"], False),
                                 targets)
    print(f"stored extrema during the run: mean {np.mean(stored):.1f}, max {max(stored)}")
    print(f"update : {update_us:6.2f} us/call (bar <= 10)   thesis Alg. 1: "
          f"{thesis_update_us:7.2f} us "
          f"-> {thesis_update_us / update_us:5.1f}x")
    print(f"inverse: {inverse_us:6.2f} us/call (bar <= 100)  thesis App. B: "
          f"{thesis_inverse_us:7.2f} us "
          f"-> {thesis_inverse_us / inverse_us:5.1f}x")
    print(f"density interpolation (least-squares models): update {density_update_us:6.2f} us "
          f"({thesis_update_us / density_update_us:5.1f}x), inverse {density_inverse_us:6.2f} us "
          f"({thesis_inverse_us / density_inverse_us:5.1f}x)")


if __name__ == "__main__":
    main()
