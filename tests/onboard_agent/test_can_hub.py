"""The CAN hub the rig serves for separate processes: python-can's own socketcand interface on both ends."""

from __future__ import annotations

import socket
import time

import can
import pytest

from onboard_agent.canbus import open_bus, parse_channel
from onboard_agent.motors import CanDrives
from onboard_agent.motors.config import MotorConfig, Role
from onboard_agent.motors.emulator import DriveEmulator
from onboard_agent.sim.can_hub import CanHub
from onboard_agent.sim.rig import HardwareRig
from onboard_agent.sim.rig_process import handle
from protocol.geo import LocalFrame


def bus(hub: CanHub, channel: str) -> can.BusABC:
    return open_bus(*parse_channel(hub.channel(channel)))


def received(b: can.BusABC, timeout: float = 2.0) -> list[can.Message]:
    out = []
    while (msg := b.recv(timeout)) is not None:
        out.append(msg)
        timeout = 0.3  # the rest of a burst follows at once
    return out


def test_a_frame_reaches_every_other_client_on_its_channel_and_no_one_else():
    with CanHub() as hub:
        a, b, other = bus(hub, "can0"), bus(hub, "can0"), bus(hub, "can1")
        try:
            a.send(can.Message(arbitration_id=0x123, data=[1, 2, 0xFF], is_extended_id=False))
            a.send(can.Message(arbitration_id=0x18FF50E5, data=[], is_extended_id=True))
            got = received(b)
            assert [(m.arbitration_id, bytes(m.data), m.is_extended_id) for m in got] == [
                (0x123, b"\x01\x02\xff", False),
                (0x18FF50E5, b"", True),
            ]
            assert received(other, 0.5) == []  # another bus
            assert received(a, 0.5) == []  # a sender does not hear itself
        finally:
            for x in (a, b, other):
                x.shutdown()


def test_a_client_that_does_not_speak_the_protocol_is_told_what_is_wrong():
    with CanHub() as hub, socket.create_connection((hub.host, hub.port), timeout=5) as s:

        def say(text: str) -> str:
            s.sendall(text.encode())
            return s.recv(256).decode()

        assert s.recv(256) == b"< hi >"
        assert say("< send 123 1 01 >").startswith("< error")  # no channel open yet
        assert say("< open can0 >") == "< ok >"
        assert say("< rawmode >") == "< ok >"
        assert "malformed send" in say("< send 123 2 01 >")  # two bytes announced, one sent
        assert "malformed send" in say("< send 800 1 01 >")  # not an 11-bit identifier
        assert "unknown" in say("< bcmmode >")


def test_the_drives_come_up_and_follow_their_set_points_across_the_hub():
    config = MotorConfig()
    with CanHub() as hub:
        interface, channel = parse_channel(hub.channel("can0"))
        with DriveEmulator.for_config(channel, config, interface=interface) as emulator:
            drives = CanDrives(hub.channel("can0"), config)
            drives.start()
            try:
                traction = config.by_role(Role.TRACTION)[0].node_id
                end = time.monotonic() + 30.0
                while time.monotonic() < end and emulator.drive(traction).velocity < 100.0:
                    drives.set_wheel_speeds([1.0] * 4)
                    drives.heartbeat()
                    time.sleep(0.02)
                assert emulator.drive(traction).velocity >= 100.0  # rpm: the wheel turns
                assert drives.status().faults == ()
            finally:
                drives.close()


def test_socketcand_channels_name_their_server():
    assert parse_channel("socketcand:can0@127.0.0.1:29536") == ("socketcand", "can0@127.0.0.1:29536")
    for bad in ("socketcand:can0", "socketcand:can0@127.0.0.1", "socketcand:@127.0.0.1:1"):
        with pytest.raises(ValueError, match="CHANNEL@HOST:PORT"):
            parse_channel(bad)


def test_the_rig_answers_each_command_and_says_what_is_wrong_with_a_bad_one():
    frame = LocalFrame(8.54, 47.37)
    with HardwareRig(frame, hub_port=0) as rig:
        lon, lat = frame.to_wgs84(5.0, 3.0)
        assert handle(rig, frame, f'{{"place": {{"lon": {lon}, "lat": {lat}, "yaw_rad": 1.0}}}}') == {
            "ok": True
        }
        pose = handle(rig, frame, '{"pose": null}')
        assert pose["ok"] and abs(pose["lon"] - lon) < 1e-7 and abs(pose["yaw_rad"] - 1.0) < 1e-9
        assert handle(rig, frame, '{"radar": {"sensor": 0, "objects": [[1.5, 0.2]]}}') == {"ok": True}
        for line, words in [
            ('{"place": {"lon": 8.54}}', "lat"),
            ('{"radar": {"sensor": 7, "objects": []}}', "no radar with sensor ID 7"),
            ('{"fly": 1}', "unknown command 'fly'"),
            ("not json", "JSONDecodeError"),
        ]:
            answer = handle(rig, frame, line)
            assert not answer["ok"] and words in answer["error"], answer
