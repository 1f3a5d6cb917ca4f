"""The ARS408 radar driver against the radar emulator on a python-can virtual bus."""

from __future__ import annotations

import itertools
import math
import time

import can
import pytest

from onboard_agent.radar import ars408
from onboard_agent.radar.driver import FRONT, REAR, RadarDriver
from onboard_agent.radar.emulator import RadarEmulator

_channels = itertools.count()


@pytest.fixture
def channel() -> str:
    return f"radar-test-{next(_channels)}"


def wait_for(predicate, timeout_s: float = 5.0) -> bool:
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if predicate():
            return True
        time.sleep(0.01)
    return False


def test_the_dbc_encodes_the_public_bit_layout():
    # Obj_DistLong: byte 1 and the top 5 bits of byte 2, 0.2 m, offset -500; Obj_DistLat: the low 3 bits of
    # byte 2 and byte 3, 0.2 m, offset -204.6 (the sensor's published message definition)
    data = ars408.encode_general(ars408.Detection(5, 3.4, -0.6))
    assert data[0] == 5
    assert ((data[1] << 5) | (data[2] >> 3)) * 0.2 - 500 == pytest.approx(3.4)
    assert (((data[2] & 7) << 8) | data[3]) * 0.2 - 204.6 == pytest.approx(-0.6)
    back = ars408.decode_general(data)
    assert (back.obj_id, back.dist_long_m, back.dist_lat_m) == (5, pytest.approx(3.4), pytest.approx(-0.6))
    assert ars408.frame_ids(1) == (0x61A, 0x61B)


def test_the_nearest_object_in_the_corridor_forward_and_in_reverse(channel):
    with RadarEmulator(channel) as emu, RadarDriver(f"virtual:{channel}", (FRONT, REAR)) as radar:
        assert wait_for(lambda: radar.last_scan_age() < 0.5)
        assert radar.nearest(+1) is None and radar.nearest(-1) is None
        # front radar (at the body's front): a post 3 m ahead, one 2 m ahead but 4 m to the side
        emu.set_objects(0, [(3.0, 0.2), (2.0, 4.0)])
        # rear radar, looking back from the rear: someone 1.5 m behind, slightly right
        emu.set_objects(1, [(1.5, 0.5)])
        assert wait_for(lambda: radar.nearest(+1) is not None and radar.nearest(-1) is not None)
        assert radar.nearest(+1) == pytest.approx(3.0, abs=0.11)
        assert radar.nearest(-1) == pytest.approx(1.5, abs=0.11)
        behind = [o for o in radar.obstacles() if o.source == 1]
        assert behind[0].x_m == pytest.approx(-0.4 - 1.5, abs=0.11)
        assert behind[0].y_m == pytest.approx(-0.5, abs=0.11)  # its left is the mower's right


def test_a_silent_radar_makes_the_mower_blind(channel):
    with RadarEmulator(channel) as emu, RadarDriver(f"virtual:{channel}", (FRONT, REAR)) as radar:
        assert wait_for(lambda: radar.last_scan_age() < 0.5)
        emu.silence(1)
        assert wait_for(lambda: radar.last_scan_age() > 0.6)
        emu.silence(1, False)
        assert wait_for(lambda: radar.last_scan_age() < 0.5)
    never = RadarDriver(f"virtual:{channel}-nobody")
    with never:
        assert math.isinf(never.last_scan_age())


def test_an_incomplete_cycle_is_dropped_not_half_used(channel):
    bus = can.Bus(interface="virtual", channel=channel)
    radar = RadarDriver(f"virtual:{channel}", (FRONT,))
    status, general = ars408.frame_ids(0)
    with radar:

        def send(arbitration_id: int, data: bytes) -> None:
            bus.send(can.Message(arbitration_id=arbitration_id, data=data, is_extended_id=False))

        send(status, ars408.encode_status(2, 1))
        send(general, ars408.encode_general(ars408.Detection(0, 1.0, 0.0)))
        send(status, ars408.encode_status(1, 2))  # the second object of cycle 1 never came
        send(general, ars408.encode_general(ars408.Detection(0, 6.0, 0.0)))
        send(general, b"\x00")  # malformed: logged and dropped
        assert wait_for(lambda: radar.scans(0) == 1)
        assert radar.nearest(+1) == pytest.approx(6.0, abs=0.11)
    bus.shutdown()
