"""
Shape-memory-alloy spring physics shared by the bench and the tentacle plants.

Phase: a polycrystal as an ensemble of grains (``GrainEnsemble``), in the spirit of the
Müller–Achenbach–Seelecke model [Müller & Achenbach 1985; Seelecke & Müller 2004]: each
grain is a bistable unit with its own transformation temperatures A_i > M_i, shifted by the
wire's stress through Clausius–Clapeyron (T_eff = T - tau / C), and changes phase by thermal
activation over an energy barrier that vanishes at its threshold, so its rate is the attempt
rate there and falls off exponentially with the remaining barrier below it. The grains'
thresholds are spread so that the major branches are the datasheet's (As..Af on heating,
Ms..Mf on cooling, cosine shapes as in Liang & Rogers 1990). Partial cycles then close on
themselves and are wiped out by larger ones (return-point memory, Ortín 1992), because each
grain remembers only its own last switch: there is no global anchor to drift. The
activation makes the ensemble mildly rate-dependent, as real wire is.

Spring: a close-coiled helical spring whose wire carries the shear stress
``tau = 8 F D / (pi d^3)``; the axial compliance follows the phase mix (Reuss average
of the austenite and martensite shear moduli) and the transformation adds an
extension ``delta_L * xi * g(tau)`` where g is the detwinned share of martensite.

All temperatures in degC, everything else SI.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from statistics import NormalDist

import numpy as np

from .parameters import bounded


@dataclass(frozen=True)
class SpringParams:
    """Geometry and material of one nitinol coil spring."""

    wire_diameter_m: float = bounded(low=1e-5, high=0.01, doc="d")
    coil_diameter_m: float = bounded(low=1e-4, high=0.1, doc="mean coil diameter D")
    active_coils: float = bounded(low=1.0, high=500.0, doc="n")
    wire_length_m: float = bounded(low=1e-3, high=10.0, doc="heated wire length incl. legs")
    shear_modulus_austenite_pa: float = bounded(low=1e8, high=1e12)
    shear_modulus_martensite_pa: float = bounded(low=1e8, high=1e12)
    transformation_shear_strain: float = bounded(low=0.0, high=0.2, doc="gamma_L, detwinned")
    detwinning_start_pa: float = bounded(low=0.0, high=1e10,
                                         doc="shear stress where detwinning starts")
    detwinning_finish_pa: float = bounded(low=0.0, high=1e10,
                                          doc="shear stress of full detwinning")
    density_kg_m3: float = bounded(low=1000.0, high=20000.0)
    specific_heat_j_kg_k: float = bounded(low=10.0, high=5000.0)
    latent_heat_j_kg: float = bounded(low=0.0, high=1e6, doc="Delta H of the transformation")
    resistivity_austenite_ohm_m: float = bounded(low=1e-9, high=1e-3,
                                                 doc="rho_A at resistivity_reference_c")
    resistivity_martensite_ohm_m: float = bounded(low=1e-9, high=1e-3,
                                                  doc="rho_M at resistivity_reference_c")
    resistivity_coefficient_austenite_per_k: float = bounded(
        low=-0.01, high=0.01, doc="alpha_A: rho_A(T) = rho_A (1 + alpha_A (T - T_ref))")
    resistivity_coefficient_martensite_per_k: float = bounded(
        low=-0.01, high=0.01, doc="alpha_M, the same for martensite")
    resistivity_reference_c: float = bounded(low=-100.0, high=200.0, doc="T_ref")

    def __post_init__(self) -> None:
        if self.detwinning_finish_pa < self.detwinning_start_pa:
            raise ValueError("spring.detwinning_finish_pa must be >= detwinning_start_pa")

    @property
    def wire_area_m2(self) -> float:
        return math.pi * self.wire_diameter_m**2 / 4.0

    @property
    def mass_kg(self) -> float:
        return self.density_kg_m3 * self.wire_area_m2 * self.wire_length_m

    @property
    def surface_m2(self) -> float:
        return math.pi * self.wire_diameter_m * self.wire_length_m

    def stiffness_n_m(self, shear_modulus_pa: float) -> float:
        """Axial stiffness of the coil, k = G d^4 / (8 D^3 n)."""
        return shear_modulus_pa * self.wire_diameter_m**4 / (
            8.0 * self.coil_diameter_m**3 * self.active_coils)

    def shear_stress_pa(self, force_n: float) -> float:
        """Wire shear stress tau = 8 F D / (pi d^3) (no Wahl correction)."""
        return 8.0 * force_n * self.coil_diameter_m / (math.pi * self.wire_diameter_m**3)

    @property
    def transformation_extension_m(self) -> float:
        """delta_L = gamma_L pi n D^2 / d: extension of fully detwinned martensite."""
        return (self.transformation_shear_strain * math.pi * self.active_coils
                * self.coil_diameter_m**2 / self.wire_diameter_m)

    def resistance_ohm(self, martensite_fraction, temperature_c):
        """
        Return the wire's resistance R = rho L / A (thesis eq. 2.1), elementwise.

        For a coil spring L and A are the wire's own and stay put: the coil extends by twisting
        its wire, whose length does not change (the axial strain of eq. 2.1's L is a straight
        wire's), so the geometry term is a constant and everything R says is resistivity. That is
        each phase's, linear in temperature, mixed by the martensite fraction (phases in series
        along the wire, as the Müller–Achenbach–Seelecke model's resistance law mixes them): the
        mix is hysteretic in temperature because the fraction is, and load-dependent because
        the fraction's temperatures move with the stress (Clausius–Clapeyron), which is fig.
        2.5's loop for a spring. No R-phase: the plant's alloy has none (see the config).
        """
        dt = np.asarray(temperature_c, float) - self.resistivity_reference_c
        rho_m = self.resistivity_martensite_ohm_m * (
            1.0 + self.resistivity_coefficient_martensite_per_k * dt)
        rho_a = self.resistivity_austenite_ohm_m * (
            1.0 + self.resistivity_coefficient_austenite_per_k * dt)
        xi = np.asarray(martensite_fraction, float)
        return (xi * rho_m + (1.0 - xi) * rho_a) * self.wire_length_m / self.wire_area_m2


@dataclass(frozen=True)
class TransformationParams:
    """
    Zero-stress major-branch temperatures, the stress rate and the grains' kinetics.

    Zero-stress major-branch temperatures (degC, as a DSC or datasheet gives them), the
    stress rate, and the grain ensemble's microstructure and kinetics.
    """

    austenite_start_c: float = bounded(low=-100.0, high=200.0)
    austenite_finish_c: float = bounded(low=-100.0, high=200.0)
    martensite_start_c: float = bounded(low=-100.0, high=200.0)
    martensite_finish_c: float = bounded(low=-100.0, high=200.0)
    stress_rate_pa_per_k: float = bounded(low=1e5, high=1e9, doc="C (shear): dT/dtau = 1/C")
    heating_shape: float = bounded(low=0.2, high=5.0, doc="exponent q of the heating branch")
    cooling_shape: float = bounded(low=0.2, high=5.0, doc="exponent q of the cooling branch")
    grains: int = bounded(low=8, high=4096, doc="grains of the ensemble")
    threshold_correlation: float = bounded(low=0.0, high=1.0, doc="of a grain's A and M quantiles")
    grain_seed: int = bounded(low=0, high=2**31, doc="draws the microstructure, fixed per file")
    grain_switch_time_s: float = bounded(low=1e-4, high=10.0,
                                         doc="1 / attempt rate at a grain's threshold")
    activation_width_c: float = bounded(low=1e-3, high=5.0, doc="barrier per kT, in K of T_eff")

    def __post_init__(self) -> None:
        if not self.austenite_start_c < self.austenite_finish_c:
            raise ValueError("transformation: austenite_start_c must be < austenite_finish_c")
        if not self.martensite_finish_c < self.martensite_start_c:
            raise ValueError("transformation: martensite_finish_c must be < martensite_start_c")


def _cosine_branch_inverse(remaining: np.ndarray, shape: float) -> np.ndarray:
    """Return the fraction in [0, 1] at which (1 + cos(pi s^q)) / 2 equals ``remaining``."""
    return (np.arccos(np.clip(2.0 * remaining - 1.0, -1.0, 1.0)) / np.pi) ** (1.0 / shape)


def grain_thresholds(params: TransformationParams) -> tuple[np.ndarray, np.ndarray]:
    """
    (A_i, M_i) of every grain at zero stress.

    Grain i of N takes the quantile r_i = (i + 1/2) / N of the heating branch, so that the
    share of grains past their A_i on heating from martensite is exactly 1 - xi_heat(T), and
    a cooling quantile drawn from a Gaussian copula with correlation ``threshold_correlation``
    to r_i, re-ranked onto the same grid so that the share past M_i on cooling from austenite
    is exactly xi_cool(T) (Liang–Rogers cosine branches). At correlation 1 a grain cold in
    one direction is cold in the other and minor loops run flat to the far branch; below it
    their inner branches curve, as measured first-order reversal curves of NiTi do.

    A bistable grain transforms back below where it transformed: M_i < A_i. The copula can
    pair a low A with a high M, so such pairs are re-paired (``_repair_pairing``) by swapping
    cooling thresholds, which keeps both branches exact. Where the datasheet's branches
    overlap (Mf > As) the coldest grains cannot all be paired so; those keep M_i = A_i, a
    grain without hysteresis, the least change to the cooling branch.
    """
    p = params
    n = p.grains
    rank = (np.arange(n) + 0.5) / n
    rng = np.random.default_rng(p.grain_seed)
    gauss = np.array([NormalDist().inv_cdf(float(r)) for r in rank])
    rho = p.threshold_correlation
    jittered = rho * gauss + math.sqrt(max(0.0, 1.0 - rho * rho)) * rng.standard_normal(n)
    cooling_rank = np.empty(n)
    cooling_rank[np.argsort(jittered, kind="stable")] = rank
    austenite = p.austenite_start_c + (p.austenite_finish_c
                                       - p.austenite_start_c) * _cosine_branch_inverse(
        1.0 - rank, p.heating_shape)
    martensite = p.martensite_finish_c + (p.martensite_start_c
                                          - p.martensite_finish_c) * _cosine_branch_inverse(
        1.0 - cooling_rank, p.cooling_shape)
    martensite = _repair_pairing(austenite, martensite, jittered)
    return austenite, np.minimum(martensite, austenite)


def _repair_pairing(austenite: np.ndarray, martensite: np.ndarray,
                    closeness: np.ndarray) -> np.ndarray:
    """
    ``martensite`` permuted so that as few grains as possible have M_i >= A_i.

    Each such grain swaps cooling thresholds with the grain nearest it in ``closeness`` (the
    copula's draw) whose threshold lies below its A and which stays M < A after the swap (or
    was not so before), so the copula's structure is kept where it is physical; a grain no
    swap can fix is left as it is.
    """
    repaired = martensite.copy()
    for i in np.flatnonzero(repaired >= austenite):
        if repaired[i] < austenite[i]:
            continue                      # fixed by an earlier swap
        # j takes i's threshold: fine where j stays physical, or where j was not physical anyway.
        fixes = (repaired < austenite[i]) & ((repaired[i] < austenite) | (repaired >= austenite))
        candidates = np.flatnonzero(fixes)
        if candidates.size:
            j = candidates[np.argmin(np.abs(closeness[candidates] - closeness[i]))]
            repaired[i], repaired[j] = repaired[j], repaired[i]
    return repaired


# Below this many activation widths under its threshold a grain's rate is floored: the
# transition is frozen (e^-40 of the attempt rate) and exp() stays finite.
_FROZEN_BARRIER = 40.0
# The grains are integrated when T_eff has moved this far since they last were, or this long
# has passed: each integration is exact for a constant T_eff, so between them only the
# temperature's drift within the step is lost.
_GRAIN_STEP_C = 0.02
_GRAIN_STEP_MAX_S = 0.1


class GrainEnsemble:
    """
    Martensite fraction of ``count`` wires, each an ensemble of grains (module docstring).

    ``update(T, tau, dt)`` integrates each grain's two-state rate equation exactly at the
    given temperature and stress: x -> x_eq + (x - x_eq) exp(-(k_MA + k_AM) dt).
    """

    __slots__ = ("_p", "_austenite_w", "_martensite_w", "_attempt", "grain_martensite", "xi",
                 "_pending_s", "_t_last_c")

    def __init__(self, params: TransformationParams, temperature_c, shear_stress_pa,
                 count: int = 1):
        self._p = params
        austenite, martensite = grain_thresholds(params)
        # Thresholds in activation widths: the rates are exp of a difference of these.
        self._austenite_w = austenite[np.newaxis, :] / params.activation_width_c
        self._martensite_w = martensite[np.newaxis, :] / params.activation_width_c
        self._attempt = 1.0 / params.grain_switch_time_s
        t_eff = np.broadcast_to(np.asarray(self._stress_shifted(temperature_c, shear_stress_pa),
                                           float), (count,))
        # The state after cooling to the bench's ambient from above: grains whose martensite
        # threshold lies above it have transformed, the rest are still austenite.
        self.grain_martensite = (martensite[np.newaxis, :] > t_eff[:, np.newaxis]).astype(float)
        self.xi = self.grain_martensite.mean(axis=1)
        self._pending_s = 0.0
        self._t_last_c = float(t_eff[0]) if count == 1 else t_eff.copy()

    def _stress_shifted(self, temperature_c, shear_stress_pa):
        """T_eff = T - tau / C (Clausius–Clapeyron); floats or arrays (operators only)."""
        return temperature_c - shear_stress_pa / self._p.stress_rate_pa_per_k

    @property
    def count(self) -> int:
        return self.grain_martensite.shape[0]

    def update(self, temperature_c, shear_stress_pa, dt: float) -> np.ndarray:
        """Advance every grain ``dt`` s at (T, tau) (floats, or one per wire); returns xi."""
        t_eff = self._stress_shifted(temperature_c, shear_stress_pa)
        self._pending_s += dt
        moved = abs(t_eff - self._t_last_c)
        if self._pending_s < _GRAIN_STEP_MAX_S and (moved if isinstance(moved, float)
                                                    else moved.max()) < _GRAIN_STEP_C:
            return self.xi
        self._integrate(np.broadcast_to(np.asarray(t_eff, float), (self.count,)), self._pending_s)
        self._pending_s = 0.0
        self._t_last_c = t_eff if isinstance(t_eff, float) else np.array(t_eff, float)
        return self.xi

    def _integrate(self, t_eff: np.ndarray, dt: float) -> None:
        t_w = (t_eff / self._p.activation_width_c)[:, np.newaxis]
        # Rates relative to the attempt rate: 1 past the threshold, e^-(barrier / kT) before it.
        to_austenite = np.exp(_CLIP(t_w - self._austenite_w, -_FROZEN_BARRIER, 0.0))
        to_martensite = np.exp(_CLIP(self._martensite_w - t_w, -_FROZEN_BARRIER, 0.0))
        rate = to_austenite + to_martensite
        equilibrium = to_martensite / rate
        x = self.grain_martensite
        x -= equilibrium
        x *= np.exp(rate * (-self._attempt * dt))
        x += equilibrium
        self.xi = np.add.reduce(x, axis=1) / x.shape[1]


_CLIP = np.clip if not hasattr(np,
                               # the ufunc, without np.clip's wrapper
                               "_core") else np._core.umath.clip


@dataclass(frozen=True)
class ThermalParams:
    convection_factor: float = bounded(low=0.01, high=100.0,
                                       doc="times the still-air convection correlation")
    convection_extension_gain_per_m: float = bounded(low=0.0, high=1000.0,
                                                     doc="k_L in hA (1 + k_L delta)")
    emissivity: float = bounded(low=0.0, high=1.0, doc="of the wire's surface")
    extra_heat_capacity_j_k: float = bounded(low=0.0, high=100.0,
                                             doc="what is heated besides the wire")


# Dry air at 1 atm (Incropera & DeWitt, Table A.4): conductivity, kinematic viscosity and
# diffusivity at 300 K, and their power-law exponents in T fitted between the table's 300 K
# and 350 K rows, so that properties follow the film temperature.
_AIR_REFERENCE_K = 300.0
_AIR_CONDUCTIVITY_W_MK, _AIR_CONDUCTIVITY_EXPONENT = 0.0263, 0.85
_AIR_VISCOSITY_M2_S, _AIR_VISCOSITY_EXPONENT = 15.89e-6, 1.78
_AIR_DIFFUSIVITY_M2_S, _AIR_DIFFUSIVITY_EXPONENT = 22.5e-6, 1.84
_GRAVITY_M_S2 = 9.80665
_STEFAN_BOLTZMANN_W_M2K4 = 5.670374419e-8
_KELVIN = 273.15


def still_air_h_w_m2k(diameter_m: float, surface_c, ambient_c: float, emissivity: float,
                      convection_factor: float = 1.0):
    """
    Return h of a horizontal wire in still air: convection plus radiation.

    h of a horizontal wire in still air: natural convection by Churchill & Chu (1975),
    Nu = (0.60 + 0.387 Ra^(1/6) / (1 + (0.559 / Pr)^(9/16))^(8/27))^2 (valid 1e-5 < Ra < 1e12),
    with the air's properties at the film temperature, plus linearised radiation
    eps sigma (Ts^2 + Te^2)(Ts + Te) to surroundings at ambient. Floats or arrays (operators only).

    A 0.5 mm wire 40 K above 22 degC air gets about 42 + 2 W/m^2K: its Rayleigh number is
    below 1, where h grows only as dT^~0.1.
    """
    surface_k = surface_c + _KELVIN
    ambient_k = ambient_c + _KELVIN
    film = 0.5 * (surface_k + ambient_k) / _AIR_REFERENCE_K
    conductivity = _AIR_CONDUCTIVITY_W_MK * film**_AIR_CONDUCTIVITY_EXPONENT
    viscosity = _AIR_VISCOSITY_M2_S * film**_AIR_VISCOSITY_EXPONENT
    diffusivity = _AIR_DIFFUSIVITY_M2_S * film**_AIR_DIFFUSIVITY_EXPONENT
    prandtl = viscosity / diffusivity
    # beta = 1 / T_film (ideal gas); a floor keeps Ra^(1/6) finite at zero rise.
    rayleigh = _GRAVITY_M_S2 * (abs(surface_k - ambient_k) + 1e-9) * diameter_m**3 / (
        film * _AIR_REFERENCE_K * viscosity * diffusivity)
    prandtl_term = (1.0 + (0.559 / prandtl) ** (9.0 / 16.0)) ** (8.0 / 27.0)
    nusselt = (0.60 + 0.387 * rayleigh ** (1.0 / 6.0) / prandtl_term) ** 2
    radiation = emissivity * _STEFAN_BOLTZMANN_W_M2K4 * (surface_k**2
                                                         + ambient_k**2) * (surface_k + ambient_k)
    return convection_factor * nusselt * conductivity / diameter_m + radiation


def wire_heat_capacity_j_k(spring: SpringParams, thermal: ThermalParams) -> float:
    """Sensible heat capacity of what the current heats: the wire, plus the file's extra."""
    return spring.mass_kg * spring.specific_heat_j_kg_k + thermal.extra_heat_capacity_j_k


def wire_conductance_w_k(spring: SpringParams, thermal: ThermalParams, surface_c, ambient_c: float,
                         extension_m=0.0):
    """
    Return the hA of a spring's wire to ambient.

    hA of a spring's wire to ambient: ``still_air_h_w_m2k`` (with the file's convection factor)
    over its surface, growing as the coils open (hA (1 + k_L delta), eq. E.7).
    """
    h = still_air_h_w_m2k(spring.wire_diameter_m, surface_c, ambient_c, thermal.emissivity,
                          thermal.convection_factor)
    return h * spring.surface_m2 * (1.0 + thermal.convection_extension_gain_per_m * extension_m)


class SmaWire:
    """
    The heated wire of one spring or of ``count`` springs.

    The heated wire of one spring (``count=None``: floats) or of ``count`` springs (arrays):
    lumped temperature and martensite fraction.

    Joule power in, heat out through ``wire_conductance_w_k``, then the grains at the new
    temperature, and their latent heat taken from (M -> A) or given to (A -> M) the wire in the
    same step, so energy is conserved step by step. The bench steps one wire with it, the tentacle
    twelve at once; the arithmetic is written with operators only so that both run it, the bench
    without numpy's per-call cost.
    """

    def __init__(self, spring: SpringParams, transformation: TransformationParams,
                 thermal: ThermalParams,
                 ambient_c: float, shear_stress_pa, count: int | None = None):
        self.spring = spring
        self.thermal = thermal
        self.ambient_c = ambient_c
        self.heat_capacity_j_k = wire_heat_capacity_j_k(spring, thermal)
        self.latent_j = spring.mass_kg * spring.latent_heat_j_kg
        self._scalar = count is None
        self.kinetics = GrainEnsemble(transformation, ambient_c, shear_stress_pa,
                                      1 if count is None else count)
        zero = 0.0 if count is None else np.zeros(count)
        self.temperature_c = ambient_c + zero
        self.xi = self._fractions(self.kinetics.xi)
        self.energy_in_j = zero
        self.energy_convected_j = zero

    def _fractions(self, xi: np.ndarray):
        return float(xi[0]) if self._scalar else xi

    def conductance_w_k(self, extension_m):
        """Return the wire's hA to ambient now, W/K (``wire_conductance_w_k``)."""
        return wire_conductance_w_k(self.spring, self.thermal, self.temperature_c, self.ambient_c,
                                    extension_m)

    def step(self, dt: float, power_w, shear_stress_pa, extension_m):
        """Advance ``dt`` s with ``power_w`` W of Joule heat per wire; return the new fractions."""
        xi = self.xi
        convected_w = self.conductance_w_k(extension_m) * (self.temperature_c - self.ambient_c)
        heated = self.temperature_c + dt * (power_w - convected_w) / self.heat_capacity_j_k
        self.xi = self._fractions(self.kinetics.update(heated, shear_stress_pa, dt))
        self.temperature_c = heated + self.latent_j * (self.xi - xi) / self.heat_capacity_j_k
        self.energy_in_j = self.energy_in_j + power_w * dt
        self.energy_convected_j = self.energy_convected_j + convected_w * dt
        return self.xi


def detwinned_share(spring: SpringParams, shear_stress_pa):
    """
    Return g(tau), the detwinned share.

    g(tau): 0 below the detwinning start stress, 1 above its finish, cosine between
    (a float, or one per spring).
    """
    start, finish = spring.detwinning_start_pa, spring.detwinning_finish_pa
    if isinstance(shear_stress_pa, (float, int)):
        if shear_stress_pa <= start:
            return 0.0
        if shear_stress_pa >= finish or finish == start:
            return 1.0
        return 0.5 * (1.0 - math.cos(math.pi * (shear_stress_pa - start) / (finish - start)))
    if finish == start:
        return np.where(np.asarray(shear_stress_pa) >= start, 1.0, 0.0)
    progress = np.clip((np.asarray(shear_stress_pa, float) - start) / (finish - start), 0.0, 1.0)
    return 0.5 * (1.0 - np.cos(np.pi * progress))


class SpringMechanics:
    """Force–extension law F = (delta - delta_L xi g) / compliance(xi) of one spring."""

    __slots__ = ("spring", "_compliance_a", "_compliance_m", "_delta_l")

    def __init__(self, spring: SpringParams):
        self.spring = spring
        self._compliance_a = 1.0 / spring.stiffness_n_m(spring.shear_modulus_austenite_pa)
        self._compliance_m = 1.0 / spring.stiffness_n_m(spring.shear_modulus_martensite_pa)
        self._delta_l = spring.transformation_extension_m

    def compliance_m_n(self, xi: float) -> float:
        """Reuss mix of the two phases' compliances."""
        return xi * self._compliance_m + (1.0 - xi) * self._compliance_a

    def free_extension_m(self, xi: float, shear_stress_pa: float) -> float:
        """Extension at zero elastic force: the transformation (detwinning) part."""
        return self._delta_l * xi * detwinned_share(self.spring, shear_stress_pa)

    def extension_m(self, force_n: float, xi: float) -> float:
        """Return the static extension under ``force_n``."""
        tau = self.spring.shear_stress_pa(force_n)
        return force_n * self.compliance_m_n(xi) + self.free_extension_m(xi, tau)

    def force_n(self, extension_m: float, xi: float, shear_stress_pa: float) -> float:
        return (extension_m - self.free_extension_m(xi, shear_stress_pa)) / self.compliance_m_n(xi)
