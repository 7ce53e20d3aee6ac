"""
Discrete Preisach hysteresis models of SMA strain vs temperature (thesis §2.3, §3.2–3.5).

``PreisachModel`` sums FORC increments over the staircase of alternating extrema
(eq. 2.15/2.17), with the wiping-out rule applied to every input, repeated and
out-of-range ones included (inputs are clamped to the grid [beta0, alpha0]: below beta0
everything is martensite, above alpha0 everything is austenite). The staircase keeps
prefix sums of its closed trapezoids, so an update costs O(1) surface evaluations.

The FORC surfaces F(alpha, beta) and their interpolations are ``forc_surface``'s.

MISO (§2.3): several surfaces at loads ``loads_n``; the strain is interpolated linearly
in load between the two bracketing surfaces (clamped outside), or, with a load shift, the
surfaces live on an effective temperature that the load moves (Clausius-Clapeyron).

A reversible term (``set_reversible``) adds a strain linear in the real temperature per
load: thermal expansion and elastic stretch, which may fall while the wire heats.

``DualPreisachModel`` (eq. 3.2–3.4): a cooling surface used while cooling, a heating
surface used while heating; the heating surface is evaluated as the classical model of
the reflected input -T, so that its increments are those measured on heating FORCs.
"""

from __future__ import annotations

import bisect
import copy as _copy
import json
import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from .forc_surface import ForcSurface, ModelError
from .outputs import write_text
from .staircase import Staircase

FILE_FORMAT = "tentacle-preisach"
FILE_VERSION = 1


# --------------------------------------------------------------------------------------
# Models
# --------------------------------------------------------------------------------------
@dataclass(frozen=True)
class InverseResult:
    temperature_c: float
    predicted_strain: float
    clamped: bool
    reachable_min: float
    reachable_max: float


def _illinois(g, a: float, ga: float, b: float, gb: float, tolerance: float) -> float:
    """Root of monotone g on [a, b] with g(a), g(b) of opposite signs (Illinois regula falsi)."""
    side = 0
    for _ in range(60):
        if gb == ga:
            break
        c = b - gb * (b - a) / (gb - ga)
        gc = g(c)
        if abs(gc) <= tolerance or abs(b - a) < 1e-9:
            return c
        if (gc > 0) == (gb > 0):
            b, gb = c, gc
            if side == -1:
                ga *= 0.5
            side = -1
        else:
            a, ga = c, gc
            if side == 1:
                gb *= 0.5
            side = 1
    return 0.5 * (a + b)


def _load_weights(loads: list[float], load_n: float | None) -> tuple[int, int, float]:
    """Return the indices and weight of the two surfaces bracketing ``load_n`` (clamped)."""
    if len(loads) == 1 or load_n is None or not math.isfinite(load_n):
        return 0, 0, 0.0
    if load_n <= loads[0]:
        return 0, 0, 0.0
    if load_n >= loads[-1]:
        last = len(loads) - 1
        return last, last, 0.0
    k = bisect.bisect_right(loads, load_n) - 1
    return k, k + 1, (load_n - loads[k]) / (loads[k + 1] - loads[k])


@dataclass
class Provenance:
    """Where a model came from: recorded in its file."""

    method: str = "synthetic"
    bags: list[str] = field(default_factory=list)
    notes: dict[str, Any] = field(default_factory=dict)


# What a model's temperature input is: the thermocouple's reading, or the wire's temperature
# reconstructed from it and the measured power (``thermal.smooth_temperature`` offline, the
# controllers' thermal observer live). A model is fed what it was identified on.
MODEL_INPUTS = ("thermocouple", "estimated")


class PreisachModel:
    """Classical (MISO) discrete Preisach model; see the module docstring."""

    kind = "preisach"
    input_kind = "thermocouple"  # MODEL_INPUTS; set per model by identification and load_model

    def __init__(self, surfaces: list[ForcSurface], loads_n: list[float] | None,
                 offsets: list[float],
                 provenance: Provenance | None = None, measured_tops: list[float] | None = None):
        self.surfaces = surfaces
        self.loads_n = [float(x) for x in (loads_n if loads_n is not None else [math.nan])]
        self.offsets = [float(o) for o in offsets]
        self.provenance = provenance or Provenance()
        # Identified models: the saturated-austenite strain the bags measured, per load. The
        # output never exceeds it (a fitted cooling curve overshoots its flat top; see
        # identify_forc). None: the pure Preisach sum, as for synthetic models.
        self.measured_tops = None if measured_tops is None else [float(x) for x in measured_tops]
        if len(self.loads_n) != len(surfaces) or len(self.offsets) != len(surfaces) or \
                (self.measured_tops is not None and len(self.measured_tops) != len(surfaces)):
            raise ModelError("one surface, load and offset (and measured top) per load level")
        if len(surfaces) > 1 and any(b <= a for a, b in zip(self.loads_n, self.loads_n[1:])):
            raise ModelError(f"loads_n must increase, got {self.loads_n}")
        nodes = surfaces[0].nodes
        if any(not np.array_equal(s.nodes, nodes) for s in surfaces):
            raise ModelError("all load levels must share one grid")
        self.nodes = nodes
        self.load_n: float | None = None if len(surfaces) == 1 else self.loads_n[0]
        # Load interpolation by a temperature shift (Clausius-Clapeyron): the surfaces live on an
        # effective temperature T - load_shift_k * (load - reference_load), in which every load's
        # transformation sits at one place, so blending neighbouring loads shifts the loop instead
        # of mixing two. 0: the strains of neighbouring loads are blended at the same temperature.
        self.load_shift_k = 0.0
        self.reference_load = self.loads_n[0]
        # Reversible strain (thermal expansion, elastic stretch with the modulus): linear in the
        # real temperature, per load, on top of the hysteresis; it may fall while heating, which a
        # non-negative Preisach density cannot. 0: none (set_reversible).
        self.reversible_per_k = [0.0] * len(surfaces)
        self.reversible_reference_c = float(nodes[0])
        self._state = Staircase(surfaces, float(nodes[0]), float(nodes[-1]))
        self.last_temperature_c = float(nodes[0])
        # Strain at saturated martensite and austenite per load (the latter at most the measured
        # top).
        top, bottom = float(nodes[-1]), float(nodes[0])
        self._saturated = [(o, o + float(s(top, bottom))) for o, s in zip(self.offsets, surfaces)]
        if self.measured_tops is not None:
            self._saturated = [(lo, min(hi, m)) for (lo, hi),
                               m in zip(self._saturated, self.measured_tops)]

    # --- construction -------------------------------------------------------------------
    @classmethod
    def from_forc(cls, alpha: Sequence[float], beta: Sequence[float], forc, loads_n=None,
                  offset: float | Sequence[float] = 0.0, *, interpolation: str = "bicubic",
                  provenance: Provenance | None = None,
                  measured_tops: Sequence[float] | None = None) -> "PreisachModel":
        """
        Build a model from FORC increments.

        Model from FORC increments ``forc[i, j] = F(alpha[i], beta[j])`` (NaN above the
        diagonal), or ``forc[k, i, j]`` at ``loads_n[k]``.
        """
        alpha = np.asarray(alpha, dtype=float)
        beta = np.asarray(beta, dtype=float)
        if alpha.shape != beta.shape or not np.allclose(alpha, beta):
            raise ModelError("alpha and beta must be the same nodes (the grid is triangular)")
        forc = np.asarray(forc, dtype=float)
        stacks = forc[None] if forc.ndim == 2 else forc
        if loads_n is None and stacks.shape[0] != 1:
            raise ModelError("several surfaces need loads_n")
        loads = [math.nan] if loads_n is None else [float(x) for x in loads_n]
        if len(loads) != stacks.shape[0]:
            raise ModelError(f"{len(loads)} loads for {stacks.shape[0]} surfaces")
        offsets = [float(offset)] * len(loads) if np.ndim(offset) == 0 \
            else [float(o) for o in offset]
        surfaces = [ForcSurface(alpha, s, interpolation,
                                where=f"surface at {load:g} N" if math.isfinite(load)
                                else "surface") for s, load in zip(stacks, loads)]
        return cls(surfaces, loads, offsets, provenance,
                   None if measured_tops is None else list(measured_tops))

    def copy(self) -> "PreisachModel":
        new = _copy.copy(self)
        new._state = self._state.copy()
        return new

    # --- state -----------------------------------------------------------------------------
    @property
    def extrema(self) -> list[float]:
        """Return the stored alternating extrema in degC, the current input last."""
        return list(self._state.points)

    def reset(self, temperature_c: float) -> float:
        """Forget the history: saturated martensite, then heated to ``temperature_c``."""
        self._state.reset(temperature_c - self._shift(None))
        self.last_temperature_c = temperature_c
        return self.strain()

    def set_load_shift(self, shift_k_per_load: float, reference_load: float) -> None:
        """
        Interpolate between loads by a temperature shift of ``shift_k_per_load``.

        Interpolate between loads by a temperature shift of ``shift_k_per_load`` K per unit of
        load from ``reference_load`` (the surfaces must have been identified on that effective
        temperature); 0 returns to strain blending.
        """
        if not (math.isfinite(shift_k_per_load) and math.isfinite(reference_load)):
            raise ModelError(f"load shift {shift_k_per_load} K per load from {reference_load}: "
                             "not finite")
        if shift_k_per_load != 0.0 and (self.kind != "preisach" or len(self.surfaces) < 2):
            raise ModelError("a load shift needs a single-surface-set model of two or more loads")
        self.load_shift_k, self.reference_load = float(shift_k_per_load), float(reference_load)

    def set_reversible(self, per_k: Sequence[float], reference_c: float) -> None:
        """Add ``per_k[k]`` * (T - ``reference_c``) to load k's strain: its reversible part."""
        values = [float(x) for x in per_k]
        if len(values) != len(self.surfaces) or not all(math.isfinite(x) for x in values) \
                or not math.isfinite(reference_c):
            raise ModelError(f"reversible term: one finite slope per load ({len(self.surfaces)}) "
                             "and a finite "
                             f"reference temperature, got {per_k} and {reference_c}")
        if any(values) and self.kind != "preisach":
            raise ModelError("a reversible term is for the classical (least-squares) model")
        self.reversible_per_k, self.reversible_reference_c = values, float(reference_c)

    def _reversible(self, k: int, temperature_c: float) -> float:
        return self.reversible_per_k[k] * (temperature_c - self.reversible_reference_c)

    def _shift(self, load_n: float | None) -> float:
        """Real minus effective temperature at ``load_n`` (default: the last update's load), K."""
        load = self.load_n if load_n is None else load_n
        if self.load_shift_k == 0.0 or load is None or not math.isfinite(load):
            return 0.0
        return self.load_shift_k * (load - self.reference_load)

    def _weights(self, load_n: float | None):
        return _load_weights(self.loads_n, self.load_n if load_n is None else load_n)

    def _level_strain(self, k: int) -> float:
        value = self.offsets[k] + self._state.value(k)
        if self.measured_tops is not None:
            value = min(value, self.measured_tops[k])
        return value + self._reversible(k, self.last_temperature_c)

    def strain(self, load_n: float | None = None) -> float:
        """Strain of the current state at ``load_n`` (default: the last update's load)."""
        if len(self.surfaces) == 1:
            return self._level_strain(0)
        k0, k1, w = self._weights(load_n)
        e0 = self._level_strain(k0)
        if w == 0.0:
            return e0
        return (1.0 - w) * e0 + w * self._level_strain(k1)

    def update(self, temperature_c: float, load_n: float | None = None) -> float:
        """Apply one temperature sample (NaN is ignored) and return the strain."""
        if load_n is not None:
            self.load_n = load_n
        if temperature_c == temperature_c:  # not NaN
            self._state.push(temperature_c - self._shift(None))
            self.last_temperature_c = temperature_c
        return self.strain()

    def predict(self, temperatures_c: np.ndarray, loads_n: np.ndarray | None = None) -> np.ndarray:
        """Strain along a temperature history (updates the state)."""
        out = np.empty(len(temperatures_c))
        for k, temp in enumerate(np.asarray(temperatures_c, dtype=float)):
            out[k] = self.update(float(temp), None if loads_n is None else float(loads_n[k]))
        return out

    # --- inverse ------------------------------------------------------------------------------
    def _segment_strain(self, f, load_n, T):
        """Return the strain at effective temperature ``T`` on a path segment."""
        k0, k1, w = self._weights(load_n)
        real = T + self._shift(load_n)
        e0 = self.offsets[k0] + f(k0, T) + self._reversible(k0, real)
        return e0 if w == 0.0 else (1.0 - w) * e0 + w * (self.offsets[k1] + f(k1, T)
                                                         + self._reversible(k1, real))

    def saturation_strains(self, load_n: float | None = None) -> tuple[float, float]:
        """Return the strains at saturated martensite and austenite: any monotone path's ends."""
        k0, k1, w = self._weights(load_n)
        shift = self._shift(load_n)
        ends = []
        for side, t in ((0, self._state.low + shift), (1, self._state.high + shift)):
            e0 = self._saturated[k0][side] + self._reversible(k0, t)
            ends.append(e0 if w == 0.0 else (1 - w) * e0 + w
                        * (self._saturated[k1][side] + self._reversible(k1, t)))
        return ends[0], ends[1]

    def inverse_detail(self, strain_ref: float, load_n: float | None = None, *,
                       tolerance: float = 1e-7) -> InverseResult:
        """
        Return the temperature that takes the current state to ``strain_ref``, with detail.

        Temperature that takes the current state to ``strain_ref`` by monotone heating or
        cooling (whichever the target needs); the state is not changed.
        """
        result = self._inverse_effective(strain_ref, load_n, tolerance)
        shift = self._shift(load_n)
        return result if shift == 0.0 else replace(result,
                                                   temperature_c=result.temperature_c + shift)

    def _inverse_effective(self, strain_ref: float, load_n: float | None,
                           tolerance: float) -> InverseResult:
        """``inverse_detail`` on the surfaces' own (effective) temperature."""
        if not math.isfinite(strain_ref):
            raise ModelError(f"inverse: strain reference {strain_ref} is not finite")
        state = self._state
        current = self.strain(load_n)
        low, high = self.saturation_strains(load_n)
        if strain_ref == current:
            return InverseResult(state.points[-1], current, False, low, high)
        upward = strain_ref > current
        if upward and strain_ref >= high:
            return InverseResult(state.high, high, strain_ref > high + tolerance, low, high)
        if not upward and strain_ref <= low:
            return InverseResult(state.low, low, strain_ref < low - tolerance, low, high)
        e_start = current
        for t0, t1, f in state.path_segments(upward):
            e1 = self._segment_strain(f, load_n, t1)
            if (e1 >= strain_ref) if upward else (e1 <= strain_ref):
                t = _illinois(lambda T: self._segment_strain(f, load_n, T) - strain_ref,
                              t0, e_start - strain_ref, t1, e1 - strain_ref, tolerance)
                return InverseResult(t, self._segment_strain(f, load_n, t), False, low, high)
            e_start = e1
        end = state.high if upward else state.low  # pragma: no cover - saturation handled above
        return InverseResult(end, high if upward else low, True, low, high)

    def inverse(self, strain_ref: float, load_n: float | None = None) -> float:
        """Return the temperature (degC) that reaches ``strain_ref`` from the current state."""
        return self.inverse_detail(strain_ref, load_n).temperature_c

    def slope(self, load_n: float | None = None, delta_c: float = 0.25,
              upward: bool | None = None) -> float:
        """
        Return d(strain)/dT from the current state, 1/K.

        d(strain)/dT from the current state, 1/K, heating (``upward``) or cooling;
        default: the current direction. The state is not changed (gain scheduling).
        """
        if upward is None:
            upward = self._state.rising or len(self._state.points) == 1
        probe = self.copy()
        here = probe.strain(load_n)
        t0 = self.last_temperature_c
        t = t0 + (delta_c if upward else -delta_c)
        return (probe.update(t, load_n) - here) / (t - t0)

    # --- files ---------------------------------------------------------------------------
    def to_dict(self) -> dict:
        return {
            "format": FILE_FORMAT, "version": FILE_VERSION, "kind": self.kind,
            "interpolation": self.surfaces[0].interpolation,
            "nodes_c": self.nodes.tolist(),
            "loads_n": [None if not math.isfinite(x) else x for x in self.loads_n],
            "surfaces": [_surface_json(s) for s in self.surfaces],
            "offsets": self.offsets,
            **({} if self.measured_tops is None else {"measured_tops": self.measured_tops}),
            **({} if self.load_shift_k == 0.0 else {"load_shift_k_per_load": self.load_shift_k,
                                                    "reference_load": self.reference_load}),
            **({} if not any(self.reversible_per_k)
               else {"reversible_per_k": self.reversible_per_k,
                     "reversible_reference_c": self.reversible_reference_c}),
            "input": self.input_kind,
            "provenance": {"method": self.provenance.method, "bags": self.provenance.bags,
                           "notes": self.provenance.notes},
        }

    def save(self, path: str | Path) -> None:
        """Write the model file (JSON, format ``tentacle-preisach`` version 1; see docs)."""
        write_text(path, json.dumps(self.to_dict(), indent=1) + "\n")


def _surface_json(surface: ForcSurface) -> list[list[float | None]]:
    return [[None if not math.isfinite(v) else float(v) for v in row] for row in surface.forc]


class DualPreisachModel(PreisachModel):
    """
    Cooling surface while cooling, heating surface while heating (eq. 3.4).

    The heating surface holds heating FORC increments G(beta', alpha') = f_beta',alpha' -
    f_beta' (strain entering on heating from beta' after cooling from saturated
    austenite), stored on the same grid as ``heating[i, j] = G(beta=t_j, alpha=t_i)``.
    The jump at each reversal (fig. 3.7) is the difference of the two predictions.
    """

    kind = "dual"

    def __init__(self, cooling: PreisachModel, heating_forc: list[np.ndarray],
                 heating_top: list[float],
                 provenance: Provenance | None = None, direction_threshold_c: float = 0.5):
        super().__init__(cooling.surfaces, cooling.loads_n, cooling.offsets,
                         provenance or cooling.provenance,
                         cooling.measured_tops)
        # The surface in use changes only after the input has retreated this far from its
        # last extreme: a 0.25 degC thermocouple step must not flip heating/cooling.
        self.direction_threshold_c = float(direction_threshold_c)
        self._turn_from = float(cooling.nodes[0])
        nodes = cooling.nodes
        self.heating_forc = [np.asarray(h, dtype=float) for h in heating_forc]
        self.heating_top = [float(x)
                            for x in heating_top]  # strain at saturated austenite per load
        # Reflected problem: input u = -T, nodes -t reversed; F'(a', b') = G(beta=-a', alpha=-b').
        reflected_nodes = (-nodes[::-1]).tolist()
        surfaces = []
        for h in self.heating_forc:
            n = len(nodes)
            g = np.full((n, n), np.nan)
            for i in range(n):
                for j in range(i + 1):
                    g[i, j] = h[n - 1 - j, n - 1 - i]  # a' = -t_{n-1-i}, b' = -t_{n-1-j}
            surfaces.append(ForcSurface(reflected_nodes, g, cooling.surfaces[0].interpolation,
                                        where="heating surface"))
        self._heating_surfaces = surfaces
        self._reflected = Staircase(surfaces, reflected_nodes[0], reflected_nodes[-1])
        self._reflected.reset(-float(nodes[0]))  # cold: the reflected input is at its top
        self.heating = True

    def copy(self) -> "DualPreisachModel":
        new = super().copy()
        new._reflected = self._reflected.copy()
        return new

    def reset(self, temperature_c: float) -> float:
        self._state.reset(temperature_c)
        self._reflected.reset(-float(self.nodes[0]))
        self._reflected.push(-temperature_c)
        self.last_temperature_c = temperature_c
        self.heating = True
        self._turn_from = temperature_c
        return self.strain()

    def _heating_strain(self, load_n):
        k0, k1, w = self._weights(load_n)
        e0 = self.heating_top[k0] - self._reflected.value(k0)
        return e0 if w == 0.0 else (1 - w) * e0 + w * (self.heating_top[k1]
                                                       - self._reflected.value(k1))

    def strain(self, load_n: float | None = None) -> float:
        if self.heating:
            return self._heating_strain(load_n)
        return super().strain(load_n)

    def update(self, temperature_c: float, load_n: float | None = None) -> float:
        if load_n is not None:
            self.load_n = load_n
        if temperature_c == temperature_c:
            if self.heating:
                self._turn_from = max(self._turn_from, temperature_c)
                if temperature_c < self._turn_from - self.direction_threshold_c:
                    self.heating, self._turn_from = False, temperature_c
            else:
                self._turn_from = min(self._turn_from, temperature_c)
                if temperature_c > self._turn_from + self.direction_threshold_c:
                    self.heating, self._turn_from = True, temperature_c
            self._state.push(temperature_c)
            self._reflected.push(-temperature_c)
            self.last_temperature_c = temperature_c
        return self.strain()

    def inverse_detail(self, strain_ref: float, load_n: float | None = None, *,
                       tolerance: float = 1e-6):
        """Bisection on a copy (the dual model has no single monotone staircase sum)."""
        current = self.strain(load_n)
        upward = strain_ref > current
        lo_t = self.last_temperature_c
        hi_t = float(self.nodes[-1] if upward else self.nodes[0])

        def at(T):
            probe = self.copy()
            return probe.update(T, load_n)

        end = at(hi_t)
        low, high = (at(float(self.nodes[0])), at(float(self.nodes[-1])))
        if (upward and end <= strain_ref) or (not upward and end >= strain_ref):
            return InverseResult(hi_t, end, True, low, high)
        a, b = lo_t, hi_t
        for _ in range(40):
            mid = 0.5 * (a + b)
            if (at(mid) < strain_ref) == upward:
                a = mid
            else:
                b = mid
        t = 0.5 * (a + b)
        return InverseResult(t, at(t), False, low, high)

    def to_dict(self) -> dict:
        data = super().to_dict()
        data["heating_surfaces"] = [[[None if not math.isfinite(v) else float(v) for v in row]
                                     for row in h]
                                    for h in self.heating_forc]
        data["heating_top"] = self.heating_top
        data["direction_threshold_c"] = self.direction_threshold_c
        return data
