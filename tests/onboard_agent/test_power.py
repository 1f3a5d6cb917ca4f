"""The power model: generator and battery share the load, the battery carries it alone, and alerts fire."""

from __future__ import annotations

import pytest

from onboard_agent.power import PowerAlert, PowerConfig, PowerSource, PowerSystem

CONFIG = PowerConfig()


def running(soc: float = 60.0, **kwargs) -> PowerSystem:
    """Engine started at t=0 and at speed by t=10 s, 2 kW of traction, blades on."""
    power = PowerSystem(CONFIG, battery_soc_pct=soc, **kwargs)
    power.start_engine()
    power.set_load(2000.0, blade_on=True)
    power.update(10.0)
    return power


def test_engine_drives_the_generator_which_supplies_the_load_and_charges_the_battery():
    power = PowerSystem(CONFIG, battery_soc_pct=60.0)
    assert power.update(0.0).source is PowerSource.BATTERY
    assert power.start_engine()
    assert not power.update(1.0).generator_on, "the generator is up before the engine is at speed"
    reading = running().update(3600.0)
    assert reading.source is PowerSource.GENERATOR and reading.alerts == ()
    assert reading.generator_ac_v == 220.0 and reading.charger_dc_v == 180.0
    assert reading.engine_rpm == CONFIG.engine_governed_rpm and reading.blade_available
    assert reading.battery_w == -CONFIG.battery_max_charge_w, "the surplus should charge the battery"
    # 2 kW into 7.2 kWh for (3600 - ~2) s: about +27.7 %
    assert reading.battery_soc_pct == pytest.approx(60.0 + 2000 / 7200 * 100, abs=0.2)
    telemetry = reading.telemetry()
    assert telemetry["engine"]["on"] and telemetry["battery"]["soc_pct"] == round(reading.battery_soc_pct, 1)
    assert telemetry["source"] == "generator" and telemetry["alerts"] == []


def test_the_battery_supplies_alone_when_the_generator_fails():
    power = running(soc=60.0)
    soc_before = power.battery_soc_pct
    power.fail_generator()
    reading = power.update(10.0 + 360.0)
    assert reading.source is PowerSource.BATTERY and not reading.generator_on
    assert reading.charger_dc_v == 0.0
    load = 2000.0 + CONFIG.aux_w
    assert reading.battery_w == pytest.approx(load)
    assert reading.battery_soc_pct == pytest.approx(soc_before - load * 0.1 / 7200 * 100, abs=1e-6)
    assert reading.battery_v < 160 + 40 * reading.battery_soc_pct / 100, "no voltage drop under load"
    assert set(reading.alerts) == {PowerAlert.GENERATOR_FAULT, PowerAlert.BATTERY_ONLY}
    assert reading.blade_available, "the blades are driven by the engine, not the generator"

    power.fail_generator(False)
    assert power.update(380.0).source is PowerSource.GENERATOR
    assert power.reading().alerts == ()


def test_low_and_critical_battery_alerts_with_hysteresis_then_a_dead_bus():
    power = PowerSystem(CONFIG, battery_soc_pct=27.0)
    power.set_load(2000.0, blade_on=False)
    load = 2000.0 + CONFIG.aux_w
    seconds_per_pct = CONFIG.battery_capacity_wh * 36 / load
    reading = power.update(2.5 * seconds_per_pct)
    assert reading.battery_soc_pct == pytest.approx(24.5)
    assert reading.alerts == (PowerAlert.LOW_BATTERY, PowerAlert.BATTERY_ONLY)
    assert reading.messages[0].startswith("low battery: 2") and "alert below 25 %" in reading.messages[0]

    power.start_engine()  # charge back above 25 % but not above 25 + 3 %
    reading = power.update(power.now + 200.0)
    assert 25.0 < reading.battery_soc_pct < 28.0
    assert PowerAlert.LOW_BATTERY in reading.alerts, "the alert must not chatter around its threshold"
    reading = power.update(power.now + 600.0)
    assert reading.battery_soc_pct > 28.0 and PowerAlert.LOW_BATTERY not in reading.alerts

    power.stop_engine()
    reading = power.update(power.now + (reading.battery_soc_pct - 9.0) * seconds_per_pct)
    assert reading.battery_soc_pct == pytest.approx(9.0)
    assert PowerAlert.CRITICAL_BATTERY in reading.alerts and PowerAlert.LOW_BATTERY in reading.alerts
    reading = power.update(power.now + 20 * seconds_per_pct)
    assert reading.battery_soc_pct == 0.0 and reading.source is PowerSource.NONE
    assert reading.load_w == 0.0 and "DC bus down" in " ".join(reading.messages)


def test_running_out_of_fuel_stops_the_engine_and_leaves_the_battery():
    power = running(soc=90.0, fuel_l=0.5)
    reading = power.update(60.0)
    assert PowerAlert.LOW_FUEL in reading.alerts and "low fuel: 2 %" in " ".join(reading.messages)
    reading = power.update(3600.0)
    assert not reading.engine_on and reading.fuel_pct == 0.0 and not reading.blade_available
    assert reading.source is PowerSource.BATTERY
    assert {PowerAlert.FUEL_EMPTY, PowerAlert.LOW_FUEL, PowerAlert.BATTERY_ONLY} <= set(reading.alerts)
    assert power.start_engine() is False
    power.refuel()
    assert power.start_engine()
    assert power.update(3610.0).source is PowerSource.GENERATOR


def test_mowing_burns_more_fuel_than_driving_alone():
    mowing, driving = running(), running()
    driving.set_load(2000.0, blade_on=False)
    hour_mowing = mowing.update(3610.0).fuel_pct
    hour_driving = driving.update(3610.0).fuel_pct
    assert 100.0 - hour_mowing > 1.3 * (100.0 - hour_driving)
    # 6 kW of blades + ~4.6 kW of generator of 13 kW: ~0.8 load -> about 3.3 l/h of a 25 l tank
    assert 100.0 - hour_mowing == pytest.approx(100 * 3.3 / 25, rel=0.1)


def test_the_model_is_deterministic_and_independent_of_the_update_rate():
    def run(step: float) -> PowerSystem:
        power = PowerSystem(CONFIG, battery_soc_pct=50.0)
        power.start_engine()
        power.set_load(3500.0, blade_on=True)
        t = 0.0
        while t < 600.0:
            t = min(600.0, t + step)
            power.update(t)
        return power

    fine, same, coarse = run(0.2), run(0.2), run(60.0)
    assert fine.reading() == same.reading()
    assert coarse.battery_soc_pct == pytest.approx(fine.battery_soc_pct, abs=0.05)
    assert coarse.fuel_l == pytest.approx(fine.fuel_l, rel=1e-3)


def test_driving_faster_draws_more_power_from_the_bus():
    power = PowerSystem(CONFIG)
    power.set_motion([1.5, 1.6, 1.4, 1.5], blade_on=True)
    # 900 kg x 9.81 x 0.10 x 1.5 m/s / 0.8 = 1655 W, plus 300 W of equipment
    assert power.update(1.0).load_w == pytest.approx(1655.4 + 300.0, abs=0.5)
    power.set_motion([-0.5] * 4, blade_on=False)
    assert power.update(2.0).load_w == pytest.approx(551.8 + 300.0, abs=0.5)


def test_bad_inputs_are_refused():
    power = PowerSystem(CONFIG)
    power.update(5.0)
    with pytest.raises(ValueError, match="backwards"):
        power.update(4.0)
    with pytest.raises(ValueError, match="non-negative"):
        power.set_load(-1.0, blade_on=False)
    with pytest.raises(ValueError, match=r"0\.\.100"):
        PowerSystem(CONFIG, battery_soc_pct=120.0)
