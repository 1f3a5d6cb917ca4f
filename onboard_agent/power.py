"""The mower's hybrid power system, as a simple deterministic model for telemetry and alerts.

The seed paper (section II.4, Fig. 4): a gasoline engine is the source of all power. It drives the cutting
table directly through a transmission, and a generator through a belt; the generator's AC 220 V output feeds
a charger whose DC 180 V supplies the traction motors and the other electrical equipment and charges the
battery pack; the load is supplied jointly by the generator and the battery, and "when the generator fails
or fails to work, the power is directly supplied by the battery pack".

The model keeps just that: engine (on/off, rpm ramping to its governed speed, fuel burnt in proportion to
its load), generator (output only while the engine turns at speed and it has not failed), charger (DC bus at
180 V while the generator runs), battery (state of charge integrated from the power it gives or takes, its
voltage from a linear open-circuit curve less the drop on its internal resistance). It is driven by a clock
you pass in (``update(now)``), holds no thread and reads no clock, so a simulated day takes milliseconds and
the same inputs always give the same figures. The blades need the engine: ``blade_available`` tells the
mission executor whether cutting is possible at all.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from enum import StrEnum
from typing import Any


class PowerSource(StrEnum):
    GENERATOR = "generator"
    """Generator and charger carry the load (the battery helps at peaks and is charged with the rest)."""
    BATTERY = "battery"
    """The battery alone: the engine is off or the generator has failed."""
    NONE = "none"
    """The battery is empty and the generator is not running: the DC bus is dead."""


class PowerAlert(StrEnum):
    LOW_FUEL = "low_fuel"
    FUEL_EMPTY = "fuel_empty"
    LOW_BATTERY = "low_battery"
    CRITICAL_BATTERY = "critical_battery"
    GENERATOR_FAULT = "generator_fault"
    BATTERY_ONLY = "battery_only"


@dataclass(frozen=True)
class PowerConfig:
    fuel_tank_l: float = 25.0
    fuel_idle_l_h: float = 0.6
    fuel_full_load_l_h: float = 4.0
    engine_rated_w: float = 13_000.0
    engine_governed_rpm: float = 3000.0
    engine_rpm_rate: float = 1500.0
    """How fast the engine's speed changes, rpm per second."""
    generator_min_rpm: float = 2600.0
    """Below this the generator does not hold its 220 V."""
    generator_rated_w: float = 5000.0
    generator_ac_v: float = 220.0
    charger_dc_v: float = 180.0
    charger_efficiency: float = 0.92
    battery_capacity_wh: float = 7200.0
    """180 V x 40 Ah."""
    battery_empty_v: float = 160.0
    battery_full_v: float = 200.0
    battery_resistance_ohm: float = 0.15
    battery_max_charge_w: float = 2000.0
    blade_w: float = 6000.0
    """Mechanical power the cutting table takes from the engine while the blades turn."""
    vehicle_mass_kg: float = 900.0
    rolling_resistance: float = 0.10
    """Rolling resistance coefficient of the wheels on mown grass."""
    traction_efficiency: float = 0.80
    """Battery/DC bus to wheel: drives, motors and reducers."""
    aux_w: float = 300.0
    """Controller, GNSS, radios, radar, video: always on."""
    low_fuel_pct: float = 15.0
    low_battery_pct: float = 25.0
    critical_battery_pct: float = 10.0
    alert_hysteresis_pct: float = 3.0
    """A low-level alert clears only this far above its threshold, so it does not chatter."""


@dataclass(frozen=True)
class PowerReading:
    time: float
    engine_on: bool
    engine_rpm: float
    fuel_pct: float
    generator_on: bool
    generator_ac_v: float
    charger_dc_v: float
    battery_soc_pct: float
    battery_v: float
    battery_w: float
    """Power out of the battery (negative while it charges)."""
    load_w: float
    source: PowerSource
    blade_available: bool
    alerts: tuple[PowerAlert, ...]
    messages: tuple[str, ...]

    def telemetry(self) -> dict[str, Any]:
        return {
            "engine": {
                "on": self.engine_on,
                "rpm": round(self.engine_rpm),
                "fuel_pct": round(self.fuel_pct, 1),
            },
            "generator": {"on": self.generator_on, "ac_v": self.generator_ac_v},
            "charger": {"dc_v": self.charger_dc_v},
            "battery": {
                "soc_pct": round(self.battery_soc_pct, 1),
                "voltage_v": round(self.battery_v, 1),
                "power_w": round(self.battery_w),
            },
            "load_w": round(self.load_w),
            "source": self.source.value,
            "blade_available": self.blade_available,
            "alerts": [a.value for a in self.alerts],
        }


_MAX_STEP_S = 1.0


@dataclass
class PowerSystem:
    """The engine, generator, charger and battery, advanced by :meth:`update`."""

    config: PowerConfig = field(default_factory=PowerConfig)
    now: float = 0.0
    fuel_l: float | None = None
    battery_soc_pct: float = 80.0
    engine_on: bool = False
    engine_rpm: float = 0.0
    generator_enabled: bool = True
    generator_failed: bool = False
    traction_w: float = 0.0
    blade_on: bool = False
    _battery_w: float = field(default=0.0, init=False)
    _alerts: set[PowerAlert] = field(default_factory=set, init=False)

    def __post_init__(self) -> None:
        if self.fuel_l is None:
            self.fuel_l = self.config.fuel_tank_l
        if not 0.0 <= self.battery_soc_pct <= 100.0:
            raise ValueError(f"battery state of charge must be within 0..100 %, got {self.battery_soc_pct}")

    # -- commands ---------------------------------------------------------------------------------------

    def start_engine(self) -> bool:
        """Start the engine; False (and it stays off) with an empty tank."""
        if self._fuel <= 0.0:
            return False
        self.engine_on = True
        return True

    def stop_engine(self) -> None:
        self.engine_on = False

    def set_generator(self, enabled: bool) -> None:
        self.generator_enabled = enabled

    def fail_generator(self, failed: bool = True) -> None:
        """A generator fault (or its repair): the battery takes the whole load."""
        self.generator_failed = failed

    def set_load(self, traction_w: float, blade_on: bool) -> None:
        """The electrical power the traction drives draw now, and whether the blades turn."""
        if not (math.isfinite(traction_w) and traction_w >= 0.0):
            raise ValueError(f"traction power must be a non-negative number of watts, got {traction_w!r}")
        self.traction_w = traction_w
        self.blade_on = blade_on

    def set_motion(self, wheel_speeds_mps: Sequence[float], blade_on: bool) -> None:
        """The load from how the mower moves: rolling resistance at the mean wheel speed (flat ground)."""
        speeds = [abs(float(v)) for v in wheel_speeds_mps]
        mean_speed = sum(speeds) / len(speeds) if speeds else 0.0
        c = self.config
        self.set_load(
            c.vehicle_mass_kg * 9.81 * c.rolling_resistance * mean_speed / c.traction_efficiency, blade_on
        )

    def refuel(self, litres: float | None = None) -> None:
        self.fuel_l = (
            self.config.fuel_tank_l if litres is None else min(self.config.fuel_tank_l, self._fuel + litres)
        )

    # -- the model --------------------------------------------------------------------------------------

    @property
    def _fuel(self) -> float:
        return 0.0 if self.fuel_l is None else self.fuel_l

    @property
    def generator_running(self) -> bool:
        c = self.config
        return (
            self.engine_on
            and self.generator_enabled
            and not self.generator_failed
            and self.engine_rpm >= c.generator_min_rpm
        )

    def update(self, now: float) -> PowerReading:
        """Advance the model to ``now`` (seconds, the caller's clock) and read it."""
        if now < self.now:
            raise ValueError(f"time went backwards: {now} < {self.now}")
        while now - self.now > 1e-12:
            dt = min(_MAX_STEP_S, now - self.now)
            self._step(dt)
            self.now += dt
        self.now = now
        return self.reading()

    def _step(self, dt: float) -> None:
        c = self.config
        target_rpm = c.engine_governed_rpm if self.engine_on else 0.0
        change = c.engine_rpm_rate * dt
        self.engine_rpm = (
            min(target_rpm, self.engine_rpm + change)
            if target_rpm > self.engine_rpm
            else max(target_rpm, self.engine_rpm - change)
        )
        load = self.load_w
        soc_room = self.battery_soc_pct < 100.0
        if self.generator_running:
            available = c.generator_rated_w * c.charger_efficiency
            charge = min(c.battery_max_charge_w, max(0.0, available - load)) if soc_room else 0.0
            battery_w = max(0.0, load - available) - charge
            generator_w = (load + charge - max(0.0, load - available)) / c.charger_efficiency
        else:
            battery_w = load if self.battery_soc_pct > 0.0 else 0.0
            generator_w = 0.0
        self._battery_w = battery_w
        self.battery_soc_pct = min(
            100.0, max(0.0, self.battery_soc_pct - battery_w * dt / 3600.0 / c.battery_capacity_wh * 100.0)
        )

        if self.engine_on:
            engine_w = generator_w + (c.blade_w if self.blade_on else 0.0)
            fraction = min(1.0, engine_w / c.engine_rated_w)
            burn = (c.fuel_idle_l_h + (c.fuel_full_load_l_h - c.fuel_idle_l_h) * fraction) * dt / 3600.0
            self.fuel_l = max(0.0, self._fuel - burn)
            if self.fuel_l <= 0.0:
                self.engine_on = False  # out of fuel: the engine dies

    @property
    def load_w(self) -> float:
        return self.traction_w + self.config.aux_w

    def _battery_voltage(self) -> float:
        c = self.config
        ocv = c.battery_empty_v + (c.battery_full_v - c.battery_empty_v) * self.battery_soc_pct / 100.0
        current = self._battery_w / ocv
        return ocv - current * c.battery_resistance_ohm

    def reading(self) -> PowerReading:
        c = self.config
        generator = self.generator_running
        if generator:
            source = PowerSource.GENERATOR
        elif self.battery_soc_pct > 0.0:
            source = PowerSource.BATTERY
        else:
            source = PowerSource.NONE
        alerts, messages = self._evaluate_alerts(source)
        return PowerReading(
            time=self.now,
            engine_on=self.engine_on,
            engine_rpm=self.engine_rpm,
            fuel_pct=100.0 * self._fuel / c.fuel_tank_l,
            generator_on=generator,
            generator_ac_v=c.generator_ac_v if generator else 0.0,
            charger_dc_v=c.charger_dc_v if generator else 0.0,
            battery_soc_pct=self.battery_soc_pct,
            battery_v=self._battery_voltage(),
            battery_w=self._battery_w if source is not PowerSource.NONE else 0.0,
            load_w=self.load_w if source is not PowerSource.NONE else 0.0,
            source=source,
            blade_available=self.engine_on and self.engine_rpm >= c.generator_min_rpm,
            alerts=alerts,
            messages=messages,
        )

    def _evaluate_alerts(self, source: PowerSource) -> tuple[tuple[PowerAlert, ...], tuple[str, ...]]:
        c = self.config
        fuel_pct = 100.0 * self._fuel / c.fuel_tank_l
        soc = self.battery_soc_pct
        self._latch(PowerAlert.FUEL_EMPTY, self._fuel <= 0.0, self._fuel > 0.0)
        self._latch(
            PowerAlert.LOW_FUEL,
            fuel_pct < c.low_fuel_pct,
            fuel_pct >= c.low_fuel_pct + c.alert_hysteresis_pct,
        )
        self._latch(
            PowerAlert.LOW_BATTERY, soc < c.low_battery_pct, soc >= c.low_battery_pct + c.alert_hysteresis_pct
        )
        self._latch(
            PowerAlert.CRITICAL_BATTERY,
            soc < c.critical_battery_pct,
            soc >= c.critical_battery_pct + c.alert_hysteresis_pct,
        )
        generator_fault = self.engine_on and self.generator_enabled and self.generator_failed
        self._latch(PowerAlert.GENERATOR_FAULT, generator_fault, not generator_fault)
        self._latch(
            PowerAlert.BATTERY_ONLY, source is not PowerSource.GENERATOR, source is PowerSource.GENERATOR
        )

        text = {
            PowerAlert.FUEL_EMPTY: "fuel tank empty: engine stopped, blades unavailable",
            PowerAlert.LOW_FUEL: f"low fuel: {fuel_pct:.0f} % (alert below {c.low_fuel_pct:g} %)",
            PowerAlert.LOW_BATTERY: f"low battery: {soc:.0f} % (alert below {c.low_battery_pct:g} %)",
            PowerAlert.CRITICAL_BATTERY: f"battery critical: {soc:.0f} % (below {c.critical_battery_pct:g})",
            PowerAlert.GENERATOR_FAULT: "generator fault: no output with the engine running; battery alone",
            PowerAlert.BATTERY_ONLY: "running on battery alone"
            + ("" if source is not PowerSource.NONE else ": battery empty, DC bus down"),
        }
        alerts = tuple(a for a in PowerAlert if a in self._alerts)
        return alerts, tuple(text[a] for a in alerts)

    def _latch(self, alert: PowerAlert, raise_when: bool, clear_when: bool) -> None:
        if raise_when:
            self._alerts.add(alert)
        elif clear_when:
            self._alerts.discard(alert)
