"""The page in headless Chromium (Debian's chromium and chromium-driver,
through selenium): a recorded run loads and draws every robot and zone, the
tick advances, pause / seek / play work, hovering a robot shows its state, a
screenshot is written, and bad or truncated logs say so on the page and in
the server's output. The page's own state (window.dirac) is read back."""

from __future__ import annotations

import json
import os
import time

import pytest

from viz_browser import VizServer, chromium, missing, wait_for
from viz_runs import recorded

pytestmark = [pytest.mark.browser]
if missing():
    pytest.skip(missing(), allow_module_level=True)

SCREENSHOTS = os.environ.get("DIRAC_VIZ_SCREENSHOTS")  # keep them here (default: the test's tmp dir)


@pytest.fixture(scope="module")
def driver():
    with chromium() as d:
        yield d


@pytest.fixture(scope="module")
def log():
    return recorded()[0]


@pytest.fixture(scope="module")
def server(log):
    with VizServer("--replay", str(log)) as s:
        yield s


def state(d, js: str):
    return d.execute_script(f"return ({js});")


def test_page_draws_every_robot_and_zone_of_the_run(driver, server):
    driver.get(server.url)
    wait_for(driver, "window.dirac && dirac.meta && dirac.updates > 0", what="the first picture")
    assert state(driver, "dirac.mode") == "replay"
    assert state(driver, "dirac.frames") > 50
    driver.execute_script("dirac.send({cmd: 'speed', value: 64})")
    wait_for(driver, "dirac.frame == dirac.frames - 1", timeout=60, what="the end of the replay")
    wait_for(driver, "dirac.drawn.robots == 10", what="10 robots drawn")
    drawn = state(driver, "dirac.drawn")
    assert drawn["zones"] == 9 and drawn["robots"] == 10
    fleet = recorded()[1]
    assert drawn["leaders"] == len(set(fleet.leader_of.values())) + 1  # a ring per leader, one for the super-leader
    assert state(driver, "document.querySelectorAll('#zones tbody tr').length") == 9
    assert state(driver, "dirac.playing") is False  # stops at the end
    statuses = state(driver, "Array.from(dirac.robots.values()).map(r => r.row[3])")
    assert statuses.count(5) == 1  # robot 3 crashed: drawn dead
    assert "10 done" in state(driver, "document.getElementById('totals').textContent")
    assert server.proc.poll() is None


def test_tick_advances_and_controls_work(driver, server):
    driver.get(server.url)
    wait_for(driver, "window.dirac && dirac.updates > 0", what="the first picture")
    t0 = state(driver, "dirac.tick")
    wait_for(driver, f"dirac.tick > {max(t0, 2)}", what="the tick to advance")
    driver.find_element("id", "play").click()  # pause
    wait_for(driver, "dirac.playing === false", what="paused")
    f = state(driver, "dirac.frame")
    time.sleep(0.6)
    assert state(driver, "dirac.frame") == f, "pause did not stop the replay"
    driver.execute_script("const s = document.getElementById('seek'); s.value = 40;"
                          "s.dispatchEvent(new Event('change'));")
    wait_for(driver, "dirac.frame == 40", what="seek to frame 40")
    tick40 = state(driver, "dirac.tick")
    driver.execute_script("const s = document.getElementById('seek'); s.value = 5;"
                          "s.dispatchEvent(new Event('change'));")
    wait_for(driver, "dirac.frame == 5", what="seek back to frame 5")
    assert state(driver, "dirac.tick") < tick40
    assert state(driver, "dirac.playing") is False  # a seek keeps it paused
    driver.find_element("id", "play").click()  # play
    wait_for(driver, "dirac.frame > 6", what="playing again")


def test_hover_shows_a_robots_state_and_screenshot(driver, server, tmp_path):
    from selenium.webdriver.common.action_chains import ActionChains
    from selenium.webdriver.support.ui import Select

    driver.get(server.url)
    wait_for(driver, "window.dirac && dirac.updates > 0", what="the first picture")
    driver.execute_script("dirac.send({cmd: 'seek', frame: dirac.frames - 1})")
    wait_for(driver, "dirac.frame == dirac.frames - 1 && dirac.drawn.robots == 10", what="the last frame")
    time.sleep(0.3)  # robots glide to their cells
    x, y = state(driver, "(() => { const r = dirac.robots.get(5);"
                         " return [(r.x + 0.5) * dirac.cell, (r.y + 0.5) * dirac.cell]; })()")
    canvas = driver.find_element("id", "map")
    w, h = canvas.size["width"], canvas.size["height"]
    ActionChains(driver).move_to_element_with_offset(canvas, int(x - w / 2), int(y - h / 2)).perform()
    tip = wait_for(driver, "!document.getElementById('tip').hidden && document.getElementById('tip').textContent",
                   what="the tooltip")
    assert tip.startswith("robot 5") and "state" in tip and "cell" in tip
    ActionChains(driver).click().perform()
    assert state(driver, "document.getElementById('selected').textContent").startswith("robot 5")
    pixel = ("(() => { const r = dirac.robots.get(5), c = dirac.cell;"
             " return Array.from(document.getElementById('map').getContext('2d')"
             ".getImageData(Math.floor((r.x + 0.5) * c), Math.floor((r.y + 0.5) * c), 1, 1).data).slice(0, 3); })()")
    assert state(driver, "dirac.robots.get(5).row[3]") == 0
    wait_for(driver, f"JSON.stringify({pixel}) == '[46,125,50]'",  # idle green, where the model puts robot 5
             what="robot 5 drawn idle green at its cell")
    Select(driver.find_element("id", "colour")).select_by_value("zone")
    zone = state(driver, "dirac.robots.get(5).row[4]")
    colour = state(driver, f"ZONE_COLOURS[{zone}]")
    want = [int(colour[k:k + 2], 16) for k in (1, 3, 5)]
    wait_for(driver, f"JSON.stringify({pixel}) == '{json.dumps(want, separators=(',', ':'))}'",
             what="robot 5 in its zone's colour")
    out = os.path.join(SCREENSHOTS or str(tmp_path), "viz-replay.png")
    assert driver.save_screenshot(out)
    assert os.path.getsize(out) > 20_000


def test_truncated_log_is_shown_with_a_warning(driver, log, tmp_path):
    data = open(log, "rb").read()
    cut = tmp_path / "cut.log"
    cut.write_bytes(data[: len(data) * 2 // 3])
    with VizServer("--replay", str(cut)) as s:
        driver.get(s.url)
        wait_for(driver, "window.dirac && dirac.updates > 0", what="the first picture")
        banner = driver.find_element("id", "message")
        assert banner.is_displayed() and banner.get_attribute("class") == "warning"
        assert "truncated" in banner.text and "cut.log" in banner.text
        assert "truncated" in s.stderr()


def test_garbage_log_is_an_error_on_the_page_and_in_the_output(driver, tmp_path):
    junk = tmp_path / "junk.log"
    junk.write_bytes(os.urandom(4000))
    with VizServer("--replay", str(junk)) as s:
        driver.get(s.url)
        wait_for(driver, "window.dirac && dirac.error", what="the error")
        banner = driver.find_element("id", "message")
        assert banner.is_displayed() and banner.get_attribute("class") == "error"
        assert "not an LCM log" in banner.text
        assert state(driver, "dirac.drawn.robots") == 0
        err = s.stderr()
        assert "error" in err and "not an LCM log" in err


def test_live_view_follows_the_bus(driver, log):
    # the log played through LCM's file:// provider: the live path (a bus thread)
    with VizServer("--lcm-url", f"file://{log}?speed=4") as s:
        driver.get(s.url)
        wait_for(driver, "window.dirac && dirac.mode == 'live' && dirac.updates > 0", what="a live picture")
        wait_for(driver, "dirac.drawn.robots == 10 && dirac.tick > 10", timeout=60, what="10 robots, tick > 10")
        assert state(driver, "document.getElementById('seek').disabled") is True
        wait_for(driver, "dirac.error && dirac.error.includes('end of the log')", timeout=60, what="the end")
        assert "end of the log" in s.stderr()
