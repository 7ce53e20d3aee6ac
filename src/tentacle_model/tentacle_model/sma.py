"""Shape-memory-alloy spring physics shared by the bench and the tentacle plants.

Phase kinetics: Liang–Rogers cosine kinetics [Liang & Rogers 1990] driven by a
stress-shifted temperature ``T_eff = T - tau / C`` (Clausius–Clapeyron with one
stress-rate C for both transformations, as in Brinson 1993), with the scaled-branch
rule for reversals inside the loop (Bekker & Brinson 1997): after a reversal at
(T_r, xi_r) the new branch is the major branch scaled so that it starts at xi_r and
ends on the saturation of that direction. This gives continuous minor loops that stay
inside the major loop and merge with it, and a load increase at constant temperature
forms stress-induced martensite. Chosen over Müller–Achenbach–Seelecke because every
constant is a transformation temperature or a stress rate that a user can read off
their own spring's data sheet or DSC curve, and it costs a few float operations per
step (the bench runs >1000x real time).

Spring: a close-coiled helical spring whose wire carries the shear stress
``tau = 8 F D / (pi d^3)``; the axial compliance follows the phase mix (Reuss average
of the austenite and martensite shear moduli) and the transformation adds an
extension ``delta_L * xi * g(tau)`` where g is the detwinned share of martensite.

All temperatures in degC, everything else SI.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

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
    detwinning_start_pa: float = bounded(low=0.0, high=1e10, doc="shear stress where detwinning starts")
    detwinning_finish_pa: float = bounded(low=0.0, high=1e10, doc="shear stress of full detwinning")
    density_kg_m3: float = bounded(low=1000.0, high=20000.0)
    specific_heat_j_kg_k: float = bounded(low=10.0, high=5000.0)
    latent_heat_j_kg: float = bounded(low=0.0, high=1e6, doc="Delta H of the transformation")
    resistivity_austenite_ohm_m: float = bounded(low=1e-9, high=1e-3)
    resistivity_martensite_ohm_m: float = bounded(low=1e-9, high=1e-3)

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

    def resistance_ohm(self, martensite_fraction: float) -> float:
        rho = (martensite_fraction * self.resistivity_martensite_ohm_m
               + (1.0 - martensite_fraction) * self.resistivity_austenite_ohm_m)
        return rho * self.wire_length_m / self.wire_area_m2


@dataclass(frozen=True)
class TransformationParams:
    """Zero-stress transformation temperatures (degC) and the stress rate."""

    austenite_start_c: float = bounded(low=-100.0, high=200.0)
    austenite_finish_c: float = bounded(low=-100.0, high=200.0)
    martensite_start_c: float = bounded(low=-100.0, high=200.0)
    martensite_finish_c: float = bounded(low=-100.0, high=200.0)
    stress_rate_pa_per_k: float = bounded(low=1e5, high=1e9, doc="C (shear): dT/dtau = 1/C")
    heating_shape: float = bounded(low=0.2, high=5.0, doc="exponent q of the heating branch")
    cooling_shape: float = bounded(low=0.2, high=5.0, doc="exponent q of the cooling branch")
    reversal_threshold_c: float = bounded(low=0.0, high=5.0,
                                          doc="T_eff must retreat this far from its extreme to start a new branch")

    def __post_init__(self) -> None:
        if not self.austenite_start_c < self.austenite_finish_c:
            raise ValueError("transformation: austenite_start_c must be < austenite_finish_c")
        if not self.martensite_finish_c < self.martensite_start_c:
            raise ValueError("transformation: martensite_finish_c must be < martensite_start_c")


def _cosine_branch(s: float, shape: float) -> float:
    """(1 + cos(pi s^q)) / 2 on s in [0, 1]: 1 at s = 0, 0 at s = 1."""
    if s <= 0.0:
        return 1.0
    if s >= 1.0:
        return 0.0
    return 0.5 * (1.0 + math.cos(math.pi * s**shape))


class PhaseKinetics:
    """Martensite fraction xi(T, tau) with reversal memory (see the module docstring)."""

    __slots__ = ("_p", "xi", "_t_extreme", "_heating", "_anchor_t", "_anchor_xi")

    def __init__(self, params: TransformationParams, temperature_c: float, shear_stress_pa: float):
        self._p = params
        t_eff = self._stress_shifted(temperature_c, shear_stress_pa)
        # Start on the major cooling branch: the state after cooling to the bench's ambient.
        self.xi = self.cooling_major(t_eff)
        self._t_extreme = t_eff  # the furthest T_eff reached on the current branch
        self._heating = False
        self._anchor_t = t_eff
        self._anchor_xi = self.xi

    def _stress_shifted(self, temperature_c: float, shear_stress_pa: float) -> float:
        return temperature_c - shear_stress_pa / self._p.stress_rate_pa_per_k

    def heating_major(self, t_eff: float) -> float:
        """Martensite left on the major heating branch at stress-shifted temperature t_eff."""
        p = self._p
        return _cosine_branch((t_eff - p.austenite_start_c)
                              / (p.austenite_finish_c - p.austenite_start_c), p.heating_shape)

    def cooling_major(self, t_eff: float) -> float:
        """Martensite formed on the major cooling branch at t_eff."""
        p = self._p
        return _cosine_branch((t_eff - p.martensite_finish_c)
                              / (p.martensite_start_c - p.martensite_finish_c), p.cooling_shape)

    def _branch(self, t_eff: float) -> tuple[bool, float, float, float]:
        """(heating, anchor T_eff, anchor xi, extreme) of the branch that t_eff is on.

        A retreat smaller than ``reversal_threshold_c`` from the branch's extreme keeps
        the state (a play of that width): noise and mechanical ringing in T_eff then
        cannot ratchet the fraction through a train of microscopic minor loops.
        """
        threshold = self._p.reversal_threshold_c
        if self._heating:
            if t_eff >= self._t_extreme:
                return True, self._anchor_t, self._anchor_xi, t_eff
            if t_eff < self._t_extreme - threshold:
                return False, self._t_extreme, self.xi, t_eff
        else:
            if t_eff <= self._t_extreme:
                return False, self._anchor_t, self._anchor_xi, t_eff
            if t_eff > self._t_extreme + threshold:
                return True, self._t_extreme, self.xi, t_eff
        return self._heating, self._anchor_t, self._anchor_xi, self._t_extreme

    def _on_branch(self, t_eff: float, heating: bool, anchor_t: float, anchor_xi: float) -> float:
        if heating:
            h_anchor = self.heating_major(anchor_t)
            xi = anchor_xi * self.heating_major(t_eff) / h_anchor if h_anchor > 0.0 else 0.0
            return min(xi, anchor_xi)
        c_anchor = self.cooling_major(anchor_t)
        if c_anchor >= 1.0:
            return 1.0
        xi = 1.0 - (1.0 - anchor_xi) * (1.0 - self.cooling_major(t_eff)) / (1.0 - c_anchor)
        return max(xi, anchor_xi)

    def fraction_at(self, temperature_c: float, shear_stress_pa: float) -> float:
        """xi that ``update`` would return, without changing the state."""
        t_eff = self._stress_shifted(temperature_c, shear_stress_pa)
        heating, anchor_t, anchor_xi, extreme = self._branch(t_eff)
        if extreme != t_eff:  # inside the play: held
            return self.xi
        return self._on_branch(t_eff, heating, anchor_t, anchor_xi)

    def update(self, temperature_c: float, shear_stress_pa: float) -> float:
        """Advance to (T, tau); a reversal beyond the play anchors the new branch."""
        t_eff = self._stress_shifted(temperature_c, shear_stress_pa)
        heating, anchor_t, anchor_xi, extreme = self._branch(t_eff)
        if extreme == t_eff:
            self.xi = self._on_branch(t_eff, heating, anchor_t, anchor_xi)
        self._heating, self._anchor_t, self._anchor_xi, self._t_extreme = heating, anchor_t, anchor_xi, extreme
        return self.xi


@dataclass(frozen=True)
class ThermalParams:
    convection_w_m2k: float = bounded(low=0.1, high=10000.0, doc="h of the bare wire")
    convection_extension_gain_per_m: float = bounded(low=0.0, high=1000.0, doc="k_L in hA0 (1 + k_L delta)")
    convection_exponent: float = bounded(low=0.0, high=1.0, doc="n: h ~ (dT / dT_ref)^n, 0.25 natural convection")
    convection_reference_delta_k: float = bounded(low=0.1, high=500.0, doc="dT_ref at which h = convection_w_m2k")
    extra_heat_capacity_j_k: float = bounded(low=0.0, high=100.0, doc="crimps, thermocouple bead")


class SmaWire:
    """The heated wire of one spring: lumped temperature and martensite fraction.

    Joule power in, natural convection out (hA0 (1 + k_L delta) (|dT| / dT_ref)^n, eq. E.7),
    latent heat as an apparent heat capacity along the branch being taken, then the phase
    kinetics at the new temperature. The bench and the tentacle step their springs with it.
    """

    def __init__(self, spring: SpringParams, transformation: TransformationParams, thermal: ThermalParams,
                 ambient_c: float, shear_stress_pa: float):
        self.thermal = thermal
        self.ambient_c = ambient_c
        self.heat_capacity_j_k = spring.mass_kg * spring.specific_heat_j_kg_k + thermal.extra_heat_capacity_j_k
        self.latent_j = spring.mass_kg * spring.latent_heat_j_kg
        self._hA0 = thermal.convection_w_m2k * spring.surface_m2
        self.temperature_c = ambient_c
        self.kinetics = PhaseKinetics(transformation, ambient_c, shear_stress_pa)
        self.energy_in_j = 0.0
        self.energy_convected_j = 0.0

    @property
    def xi(self) -> float:
        return self.kinetics.xi

    def convection_w_per_k(self, extension_m: float) -> float:
        th = self.thermal
        rise = abs(self.temperature_c - self.ambient_c) / th.convection_reference_delta_k
        return self._hA0 * (1.0 + th.convection_extension_gain_per_m * extension_m) * rise**th.convection_exponent

    def step(self, dt: float, power_w: float, shear_stress_pa: float, extension_m: float) -> float:
        """Advance ``dt`` s with ``power_w`` W of Joule heat; returns the new martensite fraction."""
        xi = self.kinetics.xi
        hA = self.convection_w_per_k(extension_m)
        net_w = power_w - hA * (self.temperature_c - self.ambient_c)
        probe = 0.05 if net_w >= 0.0 else -0.05
        slope = abs(self.kinetics.fraction_at(self.temperature_c + probe, shear_stress_pa) - xi) / 0.05
        capacity = self.heat_capacity_j_k + self.latent_j * slope
        self.temperature_c += dt * net_w / capacity
        xi_new = self.kinetics.update(self.temperature_c, shear_stress_pa)
        self.energy_in_j += power_w * dt
        self.energy_convected_j += hA * (self.temperature_c - self.ambient_c) * dt
        return xi_new


def detwinned_share(spring: SpringParams, shear_stress_pa: float) -> float:
    """g(tau): 0 below the detwinning start stress, 1 above its finish, cosine between."""
    start, finish = spring.detwinning_start_pa, spring.detwinning_finish_pa
    if shear_stress_pa <= start:
        return 0.0
    if shear_stress_pa >= finish or finish == start:
        return 1.0
    return 0.5 * (1.0 - math.cos(math.pi * (shear_stress_pa - start) / (finish - start)))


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
        """Static extension under ``force_n``."""
        tau = self.spring.shear_stress_pa(force_n)
        return force_n * self.compliance_m_n(xi) + self.free_extension_m(xi, tau)

    def force_n(self, extension_m: float, xi: float, shear_stress_pa: float) -> float:
        return (extension_m - self.free_extension_m(xi, shear_stress_pa)) / self.compliance_m_n(xi)
