"""
Identify hysteresis and thermal models from recorded time series (no ROS, no bags).

- FORC identification (§3.2.2): reversal curves are cut from the recorded duty; each
  curve's FORC increments against temperature are fitted with a 5th-degree polynomial
  (fig. 3.2) and the grid nodes are interpolated between neighbouring curves in the
  reversal temperature. Cooling curves give the classical surface; heating curves the
  second surface of the dual model (eq. 3.2–3.4).
- Least squares ([34] in the thesis, never built there): one relay per grid cell, its
  state along the recorded temperature history, non-negative weights by NNLS with a
  smoothness penalty between neighbouring cells, one offset per load.

The thermal model's fit is ``thermal_identification``'s.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import nnls

from .hysteresis import DualPreisachModel, PreisachModel, Provenance


class IdentificationError(ValueError):
    """Data that cannot be identified from; the message says what and where."""


def grid_nodes(beta0: float = 25.0, alpha0: float = 64.0, step: float = 3.0) -> np.ndarray:
    """Return the thesis's Preisach grid: beta0..alpha0 in ``step`` (14 nodes by default)."""
    count = int(round((alpha0 - beta0) / step)) + 1
    return beta0 + step * np.arange(count)


def constant_holds(duty: np.ndarray, tolerance: float = 1e-6) -> list[tuple[int, int, float]]:
    """(first, last+1, duty) of every run of constant applied duty."""
    duty = np.asarray(duty, dtype=float)
    if duty.size == 0:
        return []
    edges = np.flatnonzero(np.abs(np.diff(duty)) > tolerance) + 1
    starts = np.concatenate([[0], edges])
    ends = np.concatenate([edges, [duty.size]])
    return [(int(a), int(b), float(duty[a])) for a, b in zip(starts, ends)]


@dataclass
class ReversalCurve:
    """One first-order reversal curve: reversal at ``reversal_c``, strain ``reversal_strain``."""

    reversal_c: float
    reversal_strain: float
    temperature_c: np.ndarray
    increment: np.ndarray  # FORC increment at each temperature (>= 0 by convention)
    where: str
    cooling: bool = True
    polynomial: np.poly1d | None = None
    table: tuple[np.ndarray, np.ndarray] | None = None  # monotone fit, ascending temperature


def reversal_curves(t: np.ndarray, temperature: np.ndarray, strain: np.ndarray, duty: np.ndarray,
                    *,
                    cooling: bool, where: str, sample_rate_hz: float = 2.0,
                    min_hold_s: float = 30.0,
                    min_span_c: float = 3.0,
                    saturation_duty: float | None = None) -> list[ReversalCurve]:
    """
    Cut first-order reversal curves out of a recorded duty program.

    Cooling curve (§3.2.2): a hold at duty > 0 reached from martensite (the hold before
    it at duty 0) or at saturation, then duty 0. Heating curve (eq. 3.2): a hold below
    saturation reached from saturated austenite, then a saturating hold. Saturation is
    ``saturation_duty`` (default: 95 % of the largest duty recorded).
    The reversal strain is the first sample of the second hold (the thesis's choice); the
    reversal temperature is the extreme reading of the curve, which the lagging
    thermocouple reaches a moment after the duty changed. Samples are thinned to
    ``sample_rate_hz`` as on the real bench.
    """
    t = np.asarray(t, float)
    holds = constant_holds(duty)
    if saturation_duty is None:
        saturation_duty = 0.95 * float(np.max(duty)) if np.size(duty) else 1.0
    out = []
    for k in range(1, len(holds)):
        dp = holds[k - 2][2] if k >= 2 else 0.0
        a0, a1, d0 = holds[k - 1]
        if t[a1 - 1] - t[a0] < min_hold_s:
            continue
        if cooling and not (d0 > 0.0 and (dp == 0.0 or d0 >= saturation_duty)):
            continue
        if not cooling and not (d0 < saturation_duty and dp >= saturation_duty):
            continue
        # The curve: every following hold while the duty moves one way (a step, or a slow
        # ramp), up to and including the hold that ends it (0 / saturation).
        last, previous = None, d0
        for m in range(k, len(holds)):
            d = holds[m][2]
            if (d > previous) if cooling else (d < previous):
                break
            previous = d
            long_enough = t[holds[m][1] - 1] - t[holds[m][0]] >= min_hold_s
            if long_enough and ((d == 0.0) if cooling else (d >= saturation_duty)):
                last = m
                break
        if last is None:
            continue
        b0, b1 = holds[k][0], holds[last][1]
        step = max(1, int(round((1.0 / sample_rate_hz) / max(np.median(np.diff(t[b0:b1])), 1e-9))))
        idx = np.arange(b0, b1, step)
        temp, eps = np.asarray(temperature)[idx], np.asarray(strain)[idx]
        rev_t = float(temp.max() if cooling else temp.min())
        rev_e = float(eps[0])
        increment = rev_e - eps if cooling else eps - rev_e
        if float(np.ptp(temp)) < min_span_c:
            continue
        out.append(ReversalCurve(rev_t, rev_e, temp, increment,
                                 f"{where}: {'cooling' if cooling else 'heating'} curve at "
                                 f"t={t[b0]:.1f} s "
                                 f"(reversal {rev_t:.2f} degC)", cooling))
    return out


def _run_back(values: np.ndarray) -> float:
    """Largest retreat of ``values`` below its running maximum."""
    return float(np.max(np.maximum.accumulate(values) - values)) if values.size else 0.0


def fit_curve(curve: ReversalCurve, degree: int = 5, monotone_tolerance: float = 0.10,
              absolute_tolerance: float = 0.005) -> ReversalCurve:
    """
    Polynomial of the FORC increment vs temperature (fig. 3.2), through 0 at the reversal.

    The increment must grow as the curve is traced. A curve whose data, in recording order
    (smoothed over 5 samples), runs back by more than ``monotone_tolerance`` of its range and
    more than ``absolute_tolerance`` (a few encoder counts) is refused. Recording order, not
    temperature order: the thermocouple lags and drifts with the PWM by a kelvin or so (App. D),
    which would interleave a heating ramp's last samples with its saturating hold's. The fit is
    then made monotone (running maximum) and kept as a table: a degree-5 fit of a curve that
    saturates early overshoots.
    """
    x = curve.temperature_c - curve.reversal_c
    y = curve.increment
    if x.size < degree + 2:
        raise IdentificationError(f"{curve.where}: {x.size} samples are too few for a "
                                  f"degree-{degree} fit")
    smooth = np.convolve(y, np.ones(5) / 5, mode="valid") if y.size >= 5 else y
    back = _run_back(smooth)
    span = max(float(np.ptp(y)), 1e-12)
    if back > max(monotone_tolerance * span, absolute_tolerance):
        raise IdentificationError(f"{curve.where}: the reversal curve is not monotone (its "
                                  "increment runs "
                                  f"back by {back:.4f}, {100 * back / span:.0f} % of its range)")
    # Fit on temperature bins (0.5 K means): cooling slows near ambient, so raw samples
    # crowd the cold end and would leave the polynomial free to swing near the reversal.
    edges = np.arange(x.min(), x.max() + 0.5, 0.5)
    which = np.clip(np.digitize(x, edges) - 1, 0, max(len(edges) - 2, 0))
    bins = [k for k in range(max(len(edges) - 1, 1)) if np.any(which == k)]
    xb = np.array([x[which == k].mean() for k in bins])
    yb = np.array([y[which == k].mean() for k in bins])
    degree = min(degree, max(1, len(xb) - 2))
    scale = max(float(np.max(np.abs(xb))), 1e-9)
    basis = np.vstack([(xb / scale) ** k for k in range(1, degree + 1)]).T
    coeffs, *_ = np.linalg.lstsq(basis, yb, rcond=None)
    scaled = coeffs / scale ** np.arange(1, degree + 1)
    curve.polynomial = np.poly1d(np.concatenate([scaled[::-1], [0.0]]))
    lo, hi = float(curve.temperature_c.min()), float(curve.temperature_c.max())
    temps = np.linspace(lo, hi, 200)
    values = np.maximum(curve.polynomial(temps - curve.reversal_c), 0.0)
    if curve.cooling:  # the increment grows as the temperature falls
        values = np.maximum.accumulate(values[::-1])[::-1]
    else:
        values = np.maximum.accumulate(values)
    curve.table = (temps, values)
    return curve


def _curve_value(curve: ReversalCurve, temperature: float) -> float:
    temps, values = curve.table
    return float(np.interp(temperature, temps, values))


def forc_surface(curves: list[ReversalCurve], nodes: np.ndarray, *, cooling: bool, where: str,
                 max_gap_steps: float = 2.0) -> np.ndarray:
    """
    Return the FORC nodes from fitted reversal curves, interpolated in reversal temperature.

    Cooling: ``F[i, j] = F(alpha=t_i, beta=t_j)`` from curves reversing at alpha.
    Heating: ``G[i, j] = G(beta=t_j, alpha=t_i)`` from curves reversing at beta.
    A node farther than ``max_gap_steps`` grid steps from any curve is a hole: refused.
    """
    if not curves:
        kind, cut = (("cooling", "a hold reached from martensite, then duty 0") if cooling else
                     ("heating", "a hold reached from austenite, then a saturating hold"))
        raise IdentificationError(
            f"{where}: no {kind} reversal curves found: FORC cuts them from holds of constant "
            "duty of >= 30 s "
            f"({cut}); record `./tentacle experiment forc`, or identify arbitrary histories with "
            "--method least-squares")
    curves = sorted(curves, key=lambda c: c.reversal_c)
    reversals = ", ".join(f"{c.reversal_c:.1f}" for c in curves)
    step = float(nodes[1] - nodes[0])
    n = len(nodes)
    out = np.full((n, n), np.nan)
    for i in range(n):
        out[i, i] = 0.0
        for j in range(i):
            # Interpolate in the reversal temperature; the diagonal (a curve that reverses
            # where it ends) contributes the known value 0.
            if cooling:
                at, end = nodes[i], nodes[j]
                points = [(end, 0.0)] + [(c.reversal_c,
                                          _curve_value(c,
                                                       end)) for c in curves if c.reversal_c > end]
            else:
                at, end = nodes[j], nodes[i]
                points = [(c.reversal_c,
                           _curve_value(c,
                                        end)) for c in curves if c.reversal_c < end] + [(end, 0.0)]
            xs = np.array([x for x, _ in points])
            vs = np.array([v for _, v in points])
            gap = float(np.min(np.abs(xs - at)))
            if gap > max_gap_steps * step:
                # Said against the recorded reversals only: the diagonal point above is no
                # reversal.
                recorded = np.array([c.reversal_c for c in curves])
                nearest = float(np.min(np.abs(recorded - at)))
                raise IdentificationError(
                    f"{where}: hole in the grid at alpha={nodes[i]:g}, beta={nodes[j]:g} degC: "
                    "the nearest recorded "
                    f"{'cooling' if cooling else 'heating'} reversal is {nearest:.1f} K from "
                    f"{at:g} degC "
                    f"(recorded: {reversals}); record reversals every {max_gap_steps * step:g} K "
                    "or less, "
                    "or narrow the grid (--beta0, --alpha0)")
            out[i, j] = max(0.0, float(np.interp(at, xs, vs)))
    return consistent_surface(out)


def consistent_surface(forc: np.ndarray) -> np.ndarray:
    """
    Nearest-by-construction surface with a non-negative density.

    F(alpha, beta) of any Preisach model grows with alpha and shrinks with beta; noise and
    interpolation between curves break that, and a reversal then yields strain spikes.
    Running maxima along alpha (rising) and along beta (falling) restore it.
    """
    out = forc.copy()
    n = out.shape[0]
    for j in range(n):  # along alpha for each beta
        out[j:, j] = np.maximum.accumulate(out[j:, j])
    for i in range(n):  # along beta (downwards) for each alpha
        out[i, : i + 1] = np.maximum.accumulate(out[i, : i + 1][::-1])[::-1]
    return out


@dataclass
class LoadData:
    """
    One load level's recording.

    One load level's recording: times (s after ``origin_ns``), thermocouple (degC), strain,
    applied duty.
    """

    load_n: float
    t: np.ndarray
    temperature_c: np.ndarray
    strain: np.ndarray
    duty: np.ndarray
    where: str
    # the ROS time (ns since the epoch) that t counts from; 0 for a synthetic series
    origin_ns: int = 0


def identify_forc(data: list[LoadData], nodes: np.ndarray, *, dual: bool,
                  interpolation: str = "bicubic",
                  degree: int = 5, bags: list[str] | None = None) -> PreisachModel:
    """Classical (cooling FORCs) or dual (cooling + heating FORCs) model, one surface per load."""
    data = sorted(data, key=lambda d: d.load_n)
    cooling_surfaces, heating_surfaces, offsets, tops, measured_tops = [], [], [], [], []
    for d in data:
        cool = [fit_curve(c, degree) for c in reversal_curves(d.t, d.temperature_c, d.strain,
                                                              d.duty,
                                                              cooling=True, where=d.where)]
        cooling_surfaces.append(forc_surface(cool, nodes, cooling=True, where=d.where))
        # Saturated martensite: the strain where the hottest curves end, cold.
        hottest = sorted(cool, key=lambda c: c.reversal_c)[-3:]
        offsets.append(float(np.median([c.reversal_strain - c.increment[-1] for c in hottest])))
        # Saturated austenite as measured: where the hottest curves start. The fitted surface's
        # own top (offset + F(alpha0, beta0)) lies above it when the polynomial overshoots the
        # curve's cold end, and a cooling wire would then read above full austenite.
        measured_tops.append(float(np.median([c.reversal_strain for c in hottest])))
        if dual:
            heat = [fit_curve(c, degree) for c in reversal_curves(d.t, d.temperature_c, d.strain,
                                                                  d.duty,
                                                                  cooling=False, where=d.where)]
            heating_surfaces.append(forc_surface(heat, nodes, cooling=False, where=d.where))
            # Saturated austenite on the heating side: martensite plus the whole heating increment.
            tops.append(offsets[-1] + float(heating_surfaces[-1][-1, 0]))
    loads = [d.load_n for d in data]
    provenance = Provenance("dual-forc" if dual else "forc", list(bags or []),
                            {"degree": degree, "grid_step_c": float(nodes[1] - nodes[0]),
                             "loads_n": [d.load_n for d in data]})
    cooling = PreisachModel.from_forc(nodes, nodes, np.stack(cooling_surfaces), loads, offsets,
                                      interpolation=interpolation, provenance=provenance,
                                      measured_tops=measured_tops)
    if not dual:
        return cooling
    return DualPreisachModel(cooling, heating_surfaces, tops, provenance)


def relay_states(temperature: np.ndarray, alphas: np.ndarray, betas: np.ndarray) -> np.ndarray:
    """
    State (0/1) of relays (alpha_r > beta_r) along a history that starts all off.

    Vectorised: a relay is on when its last up-crossing (T >= alpha) came after its last
    down-crossing (T <= beta). Returns (samples, relays) float array.
    """
    temperature = np.asarray(temperature, dtype=float)[:, None]
    index = np.arange(temperature.shape[0])[:, None]
    up = np.maximum.accumulate(np.where(temperature >= alphas[None, :], index, -1), axis=0)
    down = np.maximum.accumulate(np.where(temperature <= betas[None, :], index, -1), axis=0)
    return (up > down).astype(float)


def cell_fractions(temperature: np.ndarray, nodes: np.ndarray,
                   subdivisions: int = 4) -> tuple[np.ndarray, list]:
    """
    Share of each grid cell's hysterons that are on, along a history starting all off.

    Each cell (rectangles below the diagonal and the triangles on it) is sampled by
    ``subdivisions``^2 relays at sub-cell centres (those with alpha > beta on the diagonal):
    the regressors of a density that is constant per cell, the 'density' surface.
    Returns (samples x cells array, [(p, q) per cell]).
    """
    n = len(nodes)
    cells = [(p, q) for p in range(n - 1) for q in range(p + 1)]
    offsets = (np.arange(subdivisions) + 0.5) / subdivisions
    alphas, betas, owner = [], [], []
    for k, (p, q) in enumerate(cells):
        for u in offsets:
            for v in offsets:
                a = nodes[p] + u * (nodes[p + 1] - nodes[p])
                b = nodes[q] + v * (nodes[q + 1] - nodes[q])
                if p == q and not a > b:
                    continue
                alphas.append(a)
                betas.append(b)
                owner.append(k)
    states = relay_states(temperature, np.array(alphas), np.array(betas))
    owner = np.array(owner)
    counts = np.bincount(owner, minlength=len(cells))
    fractions = np.zeros((states.shape[0], len(cells)))
    np.add.at(fractions.T, owner, states.T)
    return fractions / counts, cells


def branch_temperatures(d: LoadData) -> tuple[float, float]:
    """
    Return where a history transforms: its heating and cooling branch's temperatures.

    Where a history transforms: its heating and its cooling branch's median temperature at
    half the strain's range (the branches: samples with the temperature rising, falling).
    """
    low, high = np.percentile(d.strain, [2.0, 98.0])
    near = np.abs(d.strain - 0.5 * (low + high)) <= 0.1 * (high - low)
    rising = np.gradient(d.temperature_c) > 0.0
    branches = []
    for branch, name in ((rising, "heating"), (~rising, "cooling")):
        if not np.any(near & branch):
            raise IdentificationError(f"{d.where}: its {name} branch never crosses half the "
                                      "strain's range: "
                                      "no transformation temperature for a load shift")
        branches.append(float(np.median(d.temperature_c[near & branch])))
    return branches[0], branches[1]


def transformation_temperature(d: LoadData) -> float:
    """Return the mean of ``branch_temperatures``."""
    return float(np.mean(branch_temperatures(d)))


def clausius_clapeyron_shift(data: list[LoadData], branch: str = "both") -> float:
    """
    Return the Clausius-Clapeyron shift: K per unit of load.

    K per unit of load by which the transformation moves (Clausius-Clapeyron): the slope of
    the transformation temperature against the load, least squares over the loads; ``branch``
    heating or cooling: that branch's alone (a model shifts both by one slope).
    """
    loads = np.array([d.load_n for d in data])
    if len(set(loads.tolist())) < 2:
        raise IdentificationError("a load shift needs histories at two or more loads")
    pick = {"both": transformation_temperature, "heating": lambda d: branch_temperatures(d)[0],
            "cooling": lambda d: branch_temperatures(d)[1]}[branch]
    slope, _ = np.polyfit(loads, [pick(d) for d in data], 1)
    return float(slope)


def identify_least_squares(data: list[LoadData], nodes: np.ndarray, *,
                           regularization: float = 3e-3,
                           sample_rate_hz: float = 2.0, bags: list[str] | None = None,
                           load_shift_k: float = 0.0, reversible: bool = False) -> PreisachModel:
    """
    Cell densities by NNLS from arbitrary heating/cooling histories, per load.

    The strain is linear in the weights of a density constant on each grid cell (the
    'density' surface); the regressors are the cells' switched-on shares along the
    recorded temperature (``cell_fractions``); ``regularization`` penalises differences
    between neighbouring cells, relative to the data's size.

    ``load_shift_k`` != 0: each load's history is fitted on the effective temperature
    T - load_shift_k * (load - lowest load) (``PreisachModel.set_load_shift``); the grid then
    spans every load's effective range, and the cells a load's history never reaches (beyond
    its saturation) are left to the smoothing instead of refused.

    ``reversible``: each load also gets a strain linear in the real temperature, of either sign
    (``PreisachModel.set_reversible``): thermal expansion and the elastic stretch, which make a
    real wire's strain fall while it heats outside the transformation.
    """
    n = len(nodes)
    surfaces, offsets, residuals, slopes = [], [], [], []
    reference = min(d.load_n for d in data)
    shifts = {d.load_n: load_shift_k * (d.load_n - reference) for d in data}
    for d in sorted(data, key=lambda d: d.load_n):
        dt = float(np.median(np.diff(d.t)))
        step = max(1, int(round(1.0 / (sample_rate_hz * dt))))
        shift = shifts[d.load_n]
        temp, eps = d.temperature_c[::step] - shift, d.strain[::step]
        # The regressors start every hysteron off (saturated martensite); a first sample at or
        # above alpha0 switches them all on at once, which is saturated austenite: both are defined
        # starts. Under a load shift the grid spans every load's range; this load's own is inside
        # it.
        low, high = nodes[0] + max(shifts.values()) - shift, nodes[-1] \
            - (shift - min(shifts.values()))
        if low + 3.0 < temp[0] < high - 3.0:
            raise IdentificationError(
                f"{d.where}: the history must start near a saturation: its first temperature "
                f"{temp[0] + shift:.1f} degC is neither within 3 K of martensite's (--beta0 "
                f"{low + shift:g}) nor of "
                f"austenite's (--alpha0 {high + shift:g}); set them to the wire's, or cut the "
                "history to start "
                "cold or hot")
        fractions, cells = cell_fractions(temp, nodes)
        unswitched = [cells[k] for k in np.flatnonzero(np.ptp(fractions, axis=0) == 0.0)]
        if unswitched and load_shift_k == 0.0:
            alphas = sorted({nodes[p] for p, _ in unswitched})
            betas = sorted({nodes[q] for _, q in unswitched})
            raise IdentificationError(
                f"{d.where}: hole in the grid: {len(unswitched)} of {len(cells)} cells (alpha "
                f"{alphas[0]:g}..{alphas[-1] + nodes[1] - nodes[0]:g}, beta "
                f"{betas[0]:g}..{betas[-1] + nodes[1] - nodes[0]:g} "
                f"degC) never switched along the history ({temp.min():.1f}..{temp.max():.1f} "
                "degC); "
                f"record a wider range or narrow the grid (--beta0, --alpha0)")
        index = {cell: k for k, cell in enumerate(cells)}
        pairs = [(index[(p, q)], index[(p + 1, q)]) for p, q in cells if (p + 1, q) in index]
        pairs += [(index[(p, q)], index[(p, q + 1)]) for p, q in cells if (p, q + 1) in index]
        difference = np.zeros((len(pairs), len(cells) + 1))
        for row, (a, b) in enumerate(pairs):
            difference[row, a], difference[row, b] = 1.0, -1.0
        columns = [fractions, np.ones((len(temp), 1))]
        if reversible:  # a signed slope as the difference of two non-negative ones
            rise = (temp + shift - nodes[0])[:, None]
            columns += [rise, -rise]
        design = np.hstack(columns)
        extra = design.shape[1] - len(cells)
        difference = np.hstack([difference[:, :len(cells)], np.zeros((len(pairs), extra))])
        lam = regularization * np.sqrt(len(temp))
        weights, _ = nnls(np.vstack([design, lam * difference]),
                          np.concatenate([eps, np.zeros(len(pairs))]),
                          maxiter=50 * design.shape[1])
        w, offset = weights[:len(cells)], float(weights[len(cells)])
        slopes.append(float(weights[len(cells) + 1] - weights[len(cells) + 2]) if reversible
                      else 0.0)
        residuals.append(float(np.sqrt(np.mean((design @ weights - eps) ** 2))))
        cell_w = np.zeros((n - 1, n - 1))
        for (p, q), value in zip(cells, w):
            cell_w[p, q] = value
        forc = np.full((n, n), np.nan)
        for a in range(n):
            for b in range(a + 1):
                forc[a, b] = float(np.tril(cell_w[b:a, b:a]).sum())
        surfaces.append(forc)
        offsets.append(offset)
    loads = [d.load_n for d in sorted(data, key=lambda d: d.load_n)]
    provenance = Provenance("least-squares", list(bags or []),
                            {"regularization": regularization, "sample_rate_hz": sample_rate_hz,
                             "fit_rmse": residuals, "grid_step_c": float(nodes[1] - nodes[0]),
                             "loads_n": loads,
                             "load_interpolation": "shift" if load_shift_k else "blend"})
    model = PreisachModel.from_forc(nodes, nodes, np.stack(surfaces), loads, offsets,
                                    interpolation="density", provenance=provenance)
    if load_shift_k:
        model.set_load_shift(load_shift_k, reference)
    if reversible:
        model.set_reversible(slopes, float(nodes[0]))
        provenance.notes["reversible_per_k"] = slopes
    return model


def replay(model: PreisachModel, d: LoadData) -> np.ndarray:
    """
    Replay ``model``'s strain along ``d``'s temperatures at its load.

    ``model``'s strain along ``d``'s temperatures at its load, from saturation (as
    identification assumes); ``model``'s own state is left as it was.
    """
    copy = model.copy()
    copy.reset(float(d.temperature_c[0]))
    return copy.predict(d.temperature_c, np.full(d.temperature_c.shape, d.load_n))


def history_rmse_pct(model: PreisachModel, d: LoadData) -> float:
    """``replay`` against the recorded strain: RMSE in % of its range."""
    return float(100.0 * np.sqrt(np.mean((replay(model, d) - d.strain) ** 2)) / np.ptp(d.strain))
