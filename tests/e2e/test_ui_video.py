"""The camera panel in the browser against the real backend and a simulated mower (`mower-agent run --sim`)
over Zenoh: a viewer opens the mower's camera from the fleet list and sees a frame taken moments ago (the
mower's clock is this machine's), then closes it; a mower that does not answer shows "no video"."""

from __future__ import annotations

import re
import subprocess
import sys
import time
from pathlib import Path

import pytest
from playwright.sync_api import expect

from tests.e2e.conftest import one_sim_mower_server
from tests.support.ports import free_port
from tests.system.harness import wait_for


@pytest.fixture(scope="module")
def zenoh_endpoint() -> str:
    return f"tcp/127.0.0.1:{free_port()}"


@pytest.fixture(scope="module")
def server(tmp_path_factory, zenoh_endpoint):
    data = tmp_path_factory.mktemp("e2e-camera")
    env = {"MOWFLEET_ZENOH_LISTEN": zenoh_endpoint}
    with one_sim_mower_server(data, (8.5400, 47.3700), extra_env=env) as srv:
        srv.add_user("viewer")
        wait_for(lambda: srv.api("GET", "/mowers/sim-1").json().get("online"), 60, "the simulated mower")
        yield srv


def test_video_a_viewer_opens_the_camera_and_sees_a_recent_frame(ui, page, server):
    ui.login("viewer")
    row = page.get_by_test_id("mower-list").locator("[data-mower-id=sim-1]")
    row.click()  # selects it: the camera is the selected mower's
    opened = time.time()
    row.get_by_test_id("mower-camera").click()
    panel = page.get_by_test_id("camera-panel")
    expect(panel).to_be_visible()
    expect(panel).to_have_attribute("data-captured-at", re.compile(r"^\d+(\.\d+)?$"), timeout=60_000)
    captured = float(panel.get_attribute("data-captured-at") or "nan")
    # taken after the view was opened (the mower streams only while someone watches), and not in the future
    assert opened - 1 <= captured <= time.time() + 1
    expect(page.get_by_test_id("camera-age")).to_contain_text("frame age")
    expect(page.get_by_test_id("camera-no-video")).to_be_hidden()
    # frames keep coming: a later one replaces it
    wait_for(lambda: float(panel.get_attribute("data-captured-at") or "0") > captured, 60, "a newer frame")
    ui.screenshot("camera_panel.png")
    page.get_by_test_id("camera-close").click()
    expect(panel).to_be_hidden()


def test_video_of_a_mower_that_does_not_answer_shows_no_video(ui, page, server):
    r = server.api("POST", "/mowers", json={"id": "ghost-1", "name": "Ghost"})
    assert r.status_code in (201, 409), r.text
    ui.login("viewer")
    row = page.get_by_test_id("mower-list").locator("[data-mower-id=ghost-1]")
    row.click()
    row.get_by_test_id("mower-camera").click()
    no_video = page.get_by_test_id("camera-no-video")
    expect(no_video).to_be_visible(timeout=30_000)
    expect(no_video).to_contain_text("no video")
    expect(no_video).to_contain_text("does not answer")


def test_video_a_mower_whose_camera_device_is_missing_says_so(ui, page, server, zenoh_endpoint, tmp_path):
    """A mower configured with a V4L2 camera that is not there (unplugged, or never fitted) drives on; its
    camera panel says there is no camera, and why."""
    r = server.api("POST", "/mowers", json={"id": "nocam-1", "name": "No camera"})
    assert r.status_code in (201, 409), r.text
    cmd = [Path(sys.executable).parent / "mower-agent", "run", "--id", "nocam-1", "--sim", "--zenoh"]
    cmd += [zenoh_endpoint, "--state-dir", str(tmp_path), "--camera", "/dev/video-absent"]
    with (tmp_path / "agent.log").open("ab") as log:
        agent = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT)
    try:
        wait_for(lambda: server.api("GET", "/mowers/nocam-1").json().get("online"), 120, "the mower online")
        ui.login("viewer")
        row = page.get_by_test_id("mower-list").locator("[data-mower-id=nocam-1]")
        row.click()
        row.get_by_test_id("mower-camera").click()
        no_video = page.get_by_test_id("camera-no-video")
        expect(no_video).to_be_visible(timeout=30_000)
        expect(no_video).to_contain_text("no video: the camera could not be opened")
        expect(no_video).to_contain_text("no camera at /dev/video-absent")
        expect(page.get_by_test_id("camera-panel")).not_to_have_attribute("data-captured-at", re.compile("."))
    finally:
        agent.terminate()
        agent.wait(60)
