"""
Speed of the virtual bench as a multiple of real time, and its calibration figures.

    ./tentacle exec python benchmarks/plant_speed.py

Steps the plant at the firmware's 40 Hz in one process, alone and through the firmware
(``virtual_firmware``: its 1 ms ticks, filters and the decoded sample of every period, as
every simulated run reads it), and prints both real-time factors (bar for the plant: >=
1000x) next to the figures the plant is calibrated against (thesis §2.4, §3.2, Appendix E).
"""

from __future__ import annotations

import time

from tentacle_driver.virtual_firmware import bench_firmware, step_bench
from tentacle_model.bench import BenchPlant, load_bench_params


def real_time_factor(sim_seconds: float = 600.0, through_firmware: bool = False) -> float:
    plant = BenchPlant(load_bench_params())
    firmware = bench_firmware(plant)
    period = 1.0 / plant.params.sensors.sample_rate_hz
    plant.set_duty(0.08)
    start = time.perf_counter()
    for _ in range(int(sim_seconds / period)):
        if through_firmware:
            step_bench(firmware, 0.08)
        else:
            plant.advance(period)
    return sim_seconds / (time.perf_counter() - start)


def steady(load_n: float, duty: float, seconds: float = 300.0) -> BenchPlant:
    plant = BenchPlant(load_bench_params(load_n=load_n))
    plant.set_duty(duty)
    plant.advance(seconds)
    return plant


def settling_after_grid_step(duty_from: float = 0.06, duty_to: float = 0.0675) -> float:
    """Time to come within one thermocouple step (0.25 degC) of the new steady state."""
    final = steady(2.5, duty_to).temperature_c
    plant = steady(2.5, duty_from)
    plant.set_duty(duty_to)
    t0 = plant.time_s
    while abs(plant.temperature_c - final) > 0.25:
        plant.advance(0.1)
    return plant.time_s - t0


def main() -> None:
    print(f"bench plant speed: {real_time_factor():.0f}x real time (bar >= 1000x)")
    print("  through the firmware (every simulated run): "
          f"{real_time_factor(through_firmware=True):.0f}x")
    for load in (1.5, 2.0, 2.5, 3.0):
        cold, hot = steady(load, 0.0, 30.0), steady(load, 0.15)
        print(f"  {load:.1f} N: duty 0 % -> strain {cold.strain:.3f} (xi "
              f"{cold.martensite_fraction:.2f}), "
              f"15 % -> strain {hot.strain:.3f} at {hot.temperature_c:.1f} degC (xi "
              f"{hot.martensite_fraction:.2f})")
    print("  settling after a 0.75 % duty grid step (Appendix E, ~30 s): "
          f"{settling_after_grid_step():.1f} s")


if __name__ == "__main__":
    main()
