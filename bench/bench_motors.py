"""Figures of the CAN motor layer against the drive emulator (printed, never asserted), on python-can's
in-process virtual bus and on the rig's socketcand hub over TCP on 127.0.0.1 (what a test with the agent in
a process of its own uses), side by side:

    .venv/bin/python bench/bench_motors.py

- bring-up: NMT reset, SDO configuration of the nine drives, state machine to OPERATION_ENABLED
- cost of one ``heartbeat()`` call (the per-cycle CPU time of the control loop spent on the motors)
- frames and bus load per control cycle on a 500 kbit/s bus (worst-case bit stuffing)
- stop latency: ``stop()`` until every traction drive reports velocity 0
- handshake: the control loop stops; time until every drive has quick-stopped
"""

from __future__ import annotations

import json
import threading
import time
import uuid

from onboard_agent.canbus import parse_channel
from onboard_agent.motors import CanDrives, MotorConfig
from onboard_agent.motors.emulator import DriveEmulator
from onboard_agent.sim.can_hub import CanHub

CYCLE_S = 0.02
BITRATE = 500_000


def frame_bits(data_bytes: int) -> float:
    """A standard CAN 2.0A frame, stuff bits at their worst (one per four bits of the stuffed region)."""
    stuffed = 34 + 8 * data_bytes
    return stuffed + (stuffed - 1) / 4 + 13


def wait(condition, timeout_s: float = 5.0) -> float:
    start = time.monotonic()
    while not condition():
        if time.monotonic() - start > timeout_s:
            raise TimeoutError
        time.sleep(0.001)
    return time.monotonic() - start


def main() -> None:
    rows = {"virtual": measure(None)}
    with CanHub() as hub:
        rows["socketcand hub"] = measure(hub)
    names = list(rows["virtual"])
    print(f"{'figure':36s}" + "".join(f"{bus:>16s}" for bus in rows))
    for name in names:
        print(f"{name:36s}" + "".join(f"{rows[bus][name]:>16}" for bus in rows))
    print(json.dumps(rows, indent=2))


def measure(hub: CanHub | None) -> dict[str, float | int]:
    config = MotorConfig()
    if hub is None:
        channel = f"bench-{uuid.uuid4().hex[:6]}"
        interface, agent_channel = "virtual", f"virtual:{channel}"
    else:
        agent_channel = hub.channel("can0")
        interface, channel = parse_channel(agent_channel)
    figures: dict[str, float | int] = {}
    with DriveEmulator.for_config(channel, config, deck_height_cm=20.0, interface=interface) as emu:
        drives = CanDrives(agent_channel, config)
        t0 = time.perf_counter()
        drives.start()
        figures["bring_up_s"] = round(time.perf_counter() - t0, 3)

        n = 500
        t0, c0 = time.perf_counter(), time.process_time()
        for _ in range(n):
            drives.heartbeat(time.monotonic())
        figures["heartbeat_call_us"] = round((time.perf_counter() - t0) / n * 1e6, 1)
        figures["heartbeat_cpu_us"] = round((time.process_time() - c0) / n * 1e6, 1)

        drives_n = len(config.drives)
        per_cycle_bits = drives_n * frame_bits(6) + frame_bits(0) + frame_bits(1) + drives_n * frame_bits(6)
        per_cycle_bits += drives_n * frame_bits(1) * CYCLE_S / (config.drive_heartbeat_ms / 1000)
        figures["frames_per_cycle"] = 2 * drives_n + 2
        figures["bus_load_pct_at_50hz"] = round(100 * per_cycle_bits / CYCLE_S / BITRATE, 1)

        running = threading.Event()
        running.set()

        def loop() -> None:
            while running.is_set():
                drives.heartbeat(time.monotonic())
                time.sleep(CYCLE_S)

        thread = threading.Thread(target=loop, daemon=True)
        thread.start()
        traction = [d.node_id for d in config.drives[:4]]
        drives.set_wheel_speeds([1.5] * 4)
        wait(lambda: all(emu.drive(i).velocity > 1000 for i in traction))
        drives.stop()
        figures["stop_to_standstill_ms"] = round(
            1000 * wait(lambda: all(emu.drive(i).velocity == 0 for i in traction)), 1
        )

        drives.set_wheel_speeds([1.5] * 4)
        wait(lambda: all(emu.drive(i).velocity > 1000 for i in traction))
        running.clear()
        thread.join()
        silent_since = time.monotonic()
        wait(lambda: all(emu.drive(i).velocity == 0 for i in traction))
        figures["handshake_silence_to_standstill_ms"] = round(1000 * (time.monotonic() - silent_since), 1)
        figures["handshake_timeout_ms"] = config.handshake_timeout_ms
        drives.close()
    return figures


if __name__ == "__main__":
    main()
