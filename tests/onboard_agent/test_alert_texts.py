"""Every alert the agent can raise reaches the operator as a sentence: the UI has a text for each code."""

from __future__ import annotations

import re
from pathlib import Path

from onboard_agent.agent import alert_codes
from onboard_agent.power import PowerAlert
from onboard_agent.safety import Reason

TEXTS = Path(__file__).resolve().parents[2] / "frontend" / "src" / "alert-texts.ts"


def ui_alert_texts() -> dict[str, tuple[str, str]]:
    """code -> (title, text) as written in the UI's table."""
    source = TEXTS.read_text()
    table = source[source.index("ALERT_TEXTS") : source.index("\n};")]
    entries = re.findall(r'\n  (\w+): \{\s*title: "([^"]+)",\s*text: "([^"]+)",\s*\}', table)
    return {code: (title, text) for code, title, text in entries}


def test_every_alert_code_the_agent_raises_has_an_operator_sentence():
    texts = ui_alert_texts()
    codes = alert_codes()
    # the codes come from the agent's own enums: the safety supervisor's reasons and the power system's alerts
    assert {"fix_lost", "battery_only", "critical_battery", "fuel_empty", "emergency_stop"} <= codes
    assert "no_rtk_fix" not in codes  # announced as fix_lost
    assert len(codes) == len(Reason) - 1 + len(PowerAlert)
    missing = sorted(codes - texts.keys())
    assert not missing, f"alert codes without a text in {TEXTS.name}: {missing}"
    for code in codes:
        title, text = texts[code]
        assert "_" not in title and "_" not in text, code  # words, not the code
        assert text[0].isupper() and text.endswith("."), f"{code}: {text!r} is not a sentence"
        assert len(text.split()) >= 8, f"{code}: {text!r} says too little"


def test_the_ui_table_holds_no_code_the_agent_never_raises():
    assert sorted(ui_alert_texts().keys() - alert_codes()) == []


def test_a_power_alert_carries_the_power_systems_words_not_its_code():
    from types import SimpleNamespace

    from test_agent import make_agent

    from protocol.messages import EventKind

    agent, rec = make_agent()
    reading = SimpleNamespace(
        alerts=(PowerAlert.LOW_BATTERY, PowerAlert.BATTERY_ONLY),
        messages=("low battery: 18 % (alert below 20 %)", "running on battery alone"),
    )
    agent._power_alerts(reading)
    alerts = {e.code: e.message for e in rec.events if e.kind == EventKind.alert}
    assert alerts == {
        "low_battery": "low battery: 18 % (alert below 20 %)",
        "battery_only": "running on battery alone",
    }
    agent._power_alerts(reading)  # still raised: not announced again
    assert len([e for e in rec.events if e.kind == EventKind.alert]) == 2
