"""
Why the virtual bench cools faster than the thesis's: each candidate, sized.

The thesis's PID settles its step-down 1.5 -> 1.0 in about 50 s, "limited by the slow cooling"
(§3.4.2, fig. 3.10b), and tracks a falling sine worse than a rising one (fig. 3.11a). Each
function here sizes one physical candidate for that on the plant, from the plant's own physics,
a correlation or measured data, and ``conflict_rows`` holds the heat loss that the cooling
figures ask for against the three figures that pin it today (E.2's settling, fig. 2.17a's
6.1 % duty, fig. 3.15's 3.0 A). ``benchmarks/cooling_fidelity.py`` prints them all.
"""

from __future__ import annotations

import math
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from tentacle_model.bench import (DEFAULT_BENCH_PARAMETERS, BenchGeometry, BenchPlant,
                                  load_bench_params)
from tentacle_model.sma import SpringMechanics, still_air_h_w_m2k
from tentacle_model.sma import wire_conductance_w_k, wire_heat_capacity_j_k

from .fidelity_row import Row
from .plant_fidelity import grid_step_settling_s, pid_run, pid_sine_split, steady_temperature_c

# The step-down's target and band (thesis §3.4.2: ±2 % of the setpoint).
TARGET_STRAIN = 1.0
MID_SHARE = 0.5
# Fig. 2.17a: 6.1 % duty reads 40.7 degC; fig. 3.15b heats with 3.0 A.
FIG_2_17A_DUTY, FIG_2_17A_C = 0.061, 40.7
FIG_3_15_CURRENT_A = 3.0


@dataclass(frozen=True)
class Branch:
    """A quasi-static major loop of the plant: the wire's temperature and strain per hold."""

    heating_c: np.ndarray
    heating_strain: np.ndarray
    cooling_c: np.ndarray
    cooling_strain: np.ndarray
    ambient_c: float

    def cooling_at(self, strain: float) -> float:
        """Return the wire's temperature where the cooling branch reaches ``strain``."""
        order = np.argsort(self.cooling_strain)
        return float(np.interp(strain, self.cooling_strain[order], self.cooling_c[order]))

    @property
    def cold_strain(self) -> float:
        return float(self.cooling_strain[-1])

    @property
    def hot_strain(self) -> float:
        return float(self.heating_strain.max())


def major_loop(params: Path | None = None, step: float = 0.0025, dwell_s: float = 30.0,
               top_duty: float = 0.2) -> Branch:
    """Step the duty up to ``top_duty`` and back in ``step``s, each held ``dwell_s``."""
    plant = BenchPlant(load_bench_params(params))
    up = np.arange(0.0, top_duty + 1e-9, step)
    rows = []
    for duty in np.concatenate((up, up[::-1])):
        plant.set_duty(float(duty))
        plant.advance(dwell_s)
        rows.append((plant.temperature_c, plant.strain))
    a = np.array(rows)
    n = up.size
    return Branch(a[:n, 0], a[:n, 1], a[n:, 0], a[n:, 1],
                  plant.params.environment.ambient_c)


def crossing_ratio(temperature_c: np.ndarray, strain: np.ndarray, ambient_c: float,
                   share: float) -> tuple[float, float, float]:
    """
    Return (excess at ``share``, excess at mid-stroke, their ratio) of a cooling branch.

    ``share``: the place on the stroke measured from the cold end (strain 1.0 is 14 % of the
    bench's stroke above its cold strain); excesses are K above ``ambient_c``. The ratio is
    geometry-free, so a measured wire's branch can be set beside the plant's.
    """
    cold = strain[-1]
    hot = strain[np.argmax(np.abs(strain - cold))]
    fraction = (strain - cold) / (hot - cold)
    order = np.argsort(fraction)
    at_share = float(np.interp(share, fraction[order], temperature_c[order])) - ambient_c
    at_mid = float(np.interp(MID_SHARE, fraction[order], temperature_c[order])) - ambient_c
    return at_share, at_mid, at_share / at_mid


def measured_crossing_ratios(data_dir: Path, share: float) -> dict[int, float]:
    """
    Return the ratio of ``crossing_ratio`` on each measured Flexinol cooling branch, by MPa.

    The files' tensile strain falls on heating; the cold end of the record (its last sample)
    stands for the bench's ambient, where the thesis's spring rests in martensite.
    """
    ratios = {}
    for path in sorted(data_dir.glob("filtered_data_*MPa.txt")):
        table = np.loadtxt(path, skiprows=1)
        top = int(np.argmax(table[:, 0]))
        temperature, strain = table[top:, 0], table[top:, 1]
        mpa = int(path.stem.split("_")[-1].removesuffix("MPa"))
        ratios[mpa] = crossing_ratio(temperature, strain, float(temperature[-1]), share)[2]
    return ratios


def crossing_rows(branch: Branch, data_dir: Path | None) -> list[Row]:
    """Place where the cooling branch reaches strain 1.0 against ambient and measured wires."""
    share = (TARGET_STRAIN - branch.cold_strain) / (branch.hot_strain - branch.cold_strain)
    # Its cold end (0 % duty, the wire back at ambient) is the reference, as on a measured table.
    excess, mid, ratio = crossing_ratio(branch.cooling_c, branch.cooling_strain,
                                        float(branch.cooling_c[-1]), share)
    rows = [Row("cooling branch reaches strain 1.0 at", "near ambient would slow the step-down",
                f"{branch.cooling_at(TARGET_STRAIN):.1f} degC, +{excess:.1f} K "
                f"({share:.0%} of the stroke)", None)]
    if data_dir is not None:
        measured = measured_crossing_ratios(data_dir, share)
        text = ", ".join(f"{ratio:.2f} at {mpa} MPa" for mpa, ratio in measured.items())
        rows.append(Row("... its excess over ambient / mid-stroke's", f"Flexinol: {text}",
                        f"{ratio:.2f} (+{excess:.1f} / +{mid:.1f} K)",
                        ratio <= max(measured.values())))
    return rows


def latent_rows(branch: Branch, params: Path | None = None) -> list[Row]:
    """Size the heat the forward transformation gives back on the way down, and the sensible."""
    p = load_bench_params(params)
    start_c = float(np.interp(1.5, branch.heating_strain, branch.heating_c))
    end_c = branch.cooling_at(TARGET_STRAIN)
    mass = p.spring.mass_kg
    sensible = mass * p.spring.specific_heat_j_kg_k * (start_c - end_c)
    share = (branch.hot_strain - TARGET_STRAIN) / (branch.hot_strain - branch.cold_strain)
    latent = mass * p.spring.latent_heat_j_kg * share
    return [Row("latent heat released from strain 1.5 to 1.0 / sensible",
                f"{p.spring.latent_heat_j_kg / 1e3:.1f} J/g (datasheet), in the plant",
                f"{latent * 1e3:.1f} / {sensible * 1e3:.1f} mJ ({latent / sensible:.2f})", None)]


def convection_rows(params: Path | None = None) -> list[Row]:
    """Natural convection's fall at small excess, for the wire and for the coil as a cylinder."""
    p = load_bench_params(params)
    ambient = p.environment.ambient_c
    d = p.spring.wire_diameter_m
    outer = p.spring.coil_diameter_m + d
    rows = []
    for name, diameter in (("wire", d), ("coil as a cylinder", outer)):
        h = {dt: still_air_h_w_m2k(diameter, ambient + dt, ambient, 0.0) for dt in (20.0, 2.0)}
        rows.append(Row(f"natural convection h at +20 K / +2 K ({name}, {diameter * 1e3:.1f} mm)",
                        "Churchill & Chu (1975)",
                        f"{h[20.0]:.0f} / {h[2.0]:.0f} W/m²K ({h[20.0] / h[2.0]:.2f}x)", None))
    return rows


def friction_row(params: Path | None = None) -> Row:
    """Size the dry friction that would hold the strain a band's width off its equilibrium."""
    p = load_bench_params(params)
    geometry = BenchGeometry.from_params(p)
    per_m = abs(geometry.strain(1.0) - geometry.strain(0.0)) / geometry.displacement_m(1.0)
    stiffness = 1.0 / SpringMechanics(p.spring).compliance_m_n(1.0)
    band = 0.02 * TARGET_STRAIN
    force = band / per_m * stiffness
    return Row("dry friction that holds the strain 2 % off (not in the plant)",
               "no size in the thesis (E.5: the encoder wheel's friction is felt)",
               f"{force:.2f} N ({force / p.load.force_n:.0%} of the load)", None)


def variant(convection_factor: float, base: Path | None = None,
            folder: Path | None = None) -> Path:
    """
    Write the plant with ``convection_factor`` and the circuit that keeps fig. 2.17a.

    The circuit resistance (wiring, contacts, MOSFETs) is the other constant fig. 2.17a
    pins: it is bisected so that 6.1 % duty still reads 40.7 degC, as the shipped file's was.
    """
    source = base if base is not None else DEFAULT_BENCH_PARAMETERS
    document = yaml.safe_load(source.read_text())
    document["thermal"]["convection_factor"] = convection_factor
    folder = folder if folder is not None else Path(tempfile.mkdtemp(prefix="cooling-"))
    path = folder / f"bench_convection_{convection_factor:g}.yaml"

    def reading(resistance: float) -> float:
        document["electrical"]["circuit_resistance_ohm"] = resistance
        path.write_text(yaml.safe_dump(document, sort_keys=False))
        return steady_temperature_c(path, FIG_2_17A_DUTY)

    # A reading at ambient is the firmware's overheat cut: too hot as well.
    ambient = float(document["environment"]["ambient_c"])
    low, high = 0.01, 10.0
    for _ in range(16):
        middle = math.sqrt(low * high)
        read = reading(middle)
        if read > FIG_2_17A_C or read < ambient + 1.0:
            low = middle
        else:
            high = middle
    reading(math.sqrt(low * high))
    return path


@dataclass(frozen=True)
class Variant:
    """One plant's cooling figures: what pins its heat loss and what its PID does."""

    convection_factor: float
    circuit_ohm: float
    on_current_a: float
    steady_c: float
    grid_settling_s: float
    step_up_s: float
    step_down_s: float
    sine_ratio: float


def measure_variant(path: Path, out_dir: Path) -> Variant:
    """Measure one plant file: what pins its heat loss, and its PID's cooling figures."""
    p = load_bench_params(path)
    plant = BenchPlant(p)
    plant.set_duty(1.0)
    plant.advance(0.1)
    settling = []
    for spec in ("step:1.0:1.5", "step:1.5:1.0"):
        last = pid_run(spec, out_dir / path.stem, 60.0, 120.0, path)["settling_time_s"][-1]
        settling.append(math.inf if last is None else float(last))
    split = pid_sine_split(out_dir / path.stem, path)
    return Variant(p.thermal.convection_factor, p.electrical.circuit_resistance_ohm,
                   plant.current_on_a, steady_temperature_c(path, FIG_2_17A_DUTY),
                   grid_step_settling_s(path), settling[0], settling[1], split["ratio"])


def conflict_table(variants: list[Variant]) -> str:
    """Each heat loss beside the figures that pin it and those that ask for less of it."""
    header = ("convection x", "circuit", "on-current", "6.1 % reads", "E.2 step settles",
              "step-up", "step-down", "sine fall/rise")
    bars = ("", "", f">= {FIG_3_15_CURRENT_A} A (3.15)", "40.7 (2.17a)", "20-45 s (E.2)",
            "<= 4 s", "35-70 s", ">= 2 (3.11a)")
    body = [(f"{v.convection_factor:g}", f"{v.circuit_ohm:.2f} Ω", f"{v.on_current_a:.2f} A",
             f"{v.steady_c:.1f} degC", f"{v.grid_settling_s:.1f} s", f"{v.step_up_s:.1f} s",
             f"{v.step_down_s:.1f} s", f"{v.sine_ratio:.2f}") for v in variants]
    widths = [max(len(line[i]) for line in (header, bars, *body)) for i in range(len(header))]
    lines = [" | ".join(cell.ljust(w) for cell, w in zip(line, widths))
             for line in (header, bars, *body)]
    lines.insert(2, "-+-".join("-" * w for w in widths))
    return "\n".join(lines)


def lumped_time_constants(params: Path | None = None) -> tuple[float, float]:
    """Return the wire's sensible C/G at +20 K and at +2 K over ambient, s."""
    p = load_bench_params(params)
    ambient = p.environment.ambient_c
    capacity = wire_heat_capacity_j_k(p.spring, p.thermal)
    hot, near = (capacity / wire_conductance_w_k(p.spring, p.thermal, ambient + dt, ambient)
                 for dt in (20.0, 2.0))
    return hot, near
