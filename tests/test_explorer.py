"""``buccalmass explore`` in a real headless Chromium (Debian's chromium + chromium-driver, Selenium).

The server runs in a subprocess on a free port of 127.0.0.1; the browser resolves no other
host (``--host-resolver-rules``), so a page that needed a CDN would stay blank.  Panel draws
into shadow DOM: elements are found by walking the shadow roots, and every check waits for
the websocket to deliver the change.  Skipped only where Chromium is not installed.
"""

import json
import os
import re
import shlex
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest

CHROMIUM, DRIVER = Path("/usr/bin/chromium"), Path("/usr/bin/chromedriver")
pytestmark = [
    pytest.mark.slow,
    pytest.mark.skipif(not (CHROMIUM.exists() and DRIVER.exists()), reason="needs /usr/bin/chromium and /usr/bin/chromedriver"),
]
ROOT = Path(__file__).resolve().parents[1]
ARTIFACTS = ROOT / "tests" / "artifacts"

FIND = """
const q = arguments[0], start = arguments[1];
function walk(root) {
  const hit = root.querySelector(q); if (hit) return hit;
  for (const el of root.querySelectorAll('*')) { if (el.shadowRoot) { const h = walk(el.shadowRoot); if (h) return h; } }
  return null;
}
return walk(start ? (start.shadowRoot || start) : document);
"""
FIND_ALL_CLASS = """
const out = [];
function walk(root) { for (const el of root.querySelectorAll('*')) { if (el.classList && el.classList.contains(arguments[0])) out.push(el);
                                                           if (el.shadowRoot) walk(el.shadowRoot); } }
walk(document); return out;
""".replace("arguments[0]", "cls").replace("const out = [];", "const out = [], cls = arguments[0];")


WAIT_CHANGE = """
const query = arguments[0], before = arguments[1], done = arguments[arguments.length - 1];
function walk(root) {
  const hit = root.querySelector(query); if (hit) return hit;
  for (const el of root.querySelectorAll('*')) { if (el.shadowRoot) { const h = walk(el.shadowRoot); if (h) return h; } }
  return null;
}
const host = walk(document).getRootNode().host;  // the pane's element; its content is replaced on update
const t0 = performance.now();
function poll() {
  const el = host.shadowRoot.querySelector(query);
  if (el && el.textContent !== before) { done([el.textContent, (performance.now() - t0) / 1e3]); return; }
  if (performance.now() - t0 > 30000) { done([null, null]); return; }
  requestAnimationFrame(poll);
}
poll();
"""


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def server():
    port = _free_port()
    env = dict(os.environ, PYTHONPATH=str(ROOT / "src") + os.pathsep + os.environ.get("PYTHONPATH", ""))
    log = tempfile.TemporaryFile()
    proc = subprocess.Popen([sys.executable, "-m", "buccalmass", "explore", "--port", str(port), "--no-browser"],
                            cwd=ROOT, env=env, stdout=log, stderr=subprocess.STDOUT)
    deadline = time.time() + 120
    while time.time() < deadline:
        try:
            socket.create_connection(("127.0.0.1", port), timeout=1).close()
            break
        except OSError:
            if proc.poll() is not None:
                log.seek(0)
                pytest.fail(f"explore exited: {log.read().decode()[-2000:]}")
            time.sleep(0.3)
    yield f"http://127.0.0.1:{port}/"
    proc.send_signal(signal.SIGTERM)
    try:
        proc.wait(10)
    except subprocess.TimeoutExpired:
        proc.kill()


@pytest.fixture(scope="module")
def browser(server, tmp_path_factory):
    webdriver = pytest.importorskip("selenium.webdriver")
    from selenium.webdriver.chrome.service import Service

    options = webdriver.ChromeOptions()
    options.binary_location = str(CHROMIUM)
    profile = tmp_path_factory.mktemp("chromium-profile")  # pytest's temporary folder, not a stray one in /tmp
    for arg in ("--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking", "--disable-component-update",
                "--disable-sync", "--no-first-run", f"--user-data-dir={profile}", "--window-size=1400,1000",
                "--host-resolver-rules=MAP * ~NOTFOUND , EXCLUDE 127.0.0.1"):  # no host but this one: offline
        options.add_argument(arg)
    options.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    driver = webdriver.Chrome(service=Service(str(DRIVER)), options=options)
    driver.set_script_timeout(30)
    try:
        driver.get(server)
        _wait(lambda: _find(driver, "[data-q='peak']"), driver, 120, "the page's first run")
        yield driver
    finally:
        driver.quit()


def _find(driver, query, start=None):
    return driver.execute_script(FIND, query, start)


def _text(driver, query):
    """The text of the first element matching ``query`` (read in the page: panes re-render)."""
    return driver.execute_script(FIND.replace("return walk(start", "const el = walk(start").rstrip()
                                 + "\nreturn el ? el.textContent : null;", query, None)


def _value(driver, key):
    """The value shown by the slider of control ``key`` (its handle's aria-valuenow)."""
    host = _find(driver, f".bm-{key}")
    return float(_find(driver, ".noUi-handle", host).get_attribute("aria-valuenow"))


def _wait(condition, driver, timeout=60, what="condition"):
    deadline = time.time() + timeout
    while time.time() < deadline:
        value = condition()
        if value:
            return value
        time.sleep(0.05)
    pytest.fail(f"timed out waiting for {what}")


def _cli_peak(command: str, tmp_path) -> float:
    """Run the page's command line (``buccalmass`` as ``python -m buccalmass``) and read its peak."""
    argv = shlex.split(command)
    assert argv[0] == "buccalmass" and argv[1] == "simulate"
    argv[argv.index("--out") + 1] = str(tmp_path / "run.csv")
    env = dict(os.environ, PYTHONPATH=str(ROOT / "src"))
    done = subprocess.run([sys.executable, "-m", "buccalmass", *argv[1:]], capture_output=True, text=True, env=env, cwd=ROOT)
    assert done.returncode == 0, done.stderr
    return float(re.search(r"peak protraction ([-0-9.]+) BML", done.stdout).group(1))


def test_page_loads_offline_without_console_errors(browser):
    errors = [e for e in browser.get_log("browser") if e["level"] == "SEVERE"]
    assert errors == []
    # every resource came from the local server (the browser can resolve no other host)
    foreign = browser.execute_script(
        "return performance.getEntriesByType('resource').map(e => e.name).filter(n => !n.startsWith(location.origin))")
    assert foreign == []
    assert float(_text(browser, "[data-q='peak']")) > 0.5  # the bite preset bites (paper Fig 4f)
    assert _find(browser, "canvas") is not None  # Bokeh drew
    ARTIFACTS.mkdir(exist_ok=True)
    browser.save_screenshot(str(ARTIFACTS / "explorer.png"))


def test_moving_the_onset_control_shows_the_command_lines_peak(browser, tmp_path):
    from selenium.webdriver.common.keys import Keys

    latencies = []
    for _ in range(4):  # four steps of 0.05 s to the right, each answered by a new run
        before = _text(browser, "[data-q='command']")
        handle = _find(browser, ".noUi-handle", _find(browser, ".bm-i1i3-on"))
        started = time.perf_counter()
        handle.send_keys(Keys.ARROW_RIGHT)
        changed, _ = browser.execute_async_script(WAIT_CHANGE, "[data-q='command']", before)
        assert changed is not None, "no new run within 30 s of a key press"
        latencies.append(time.perf_counter() - started)  # key press to the new run's text on the page [s]
    command = _text(browser, "[data-q='command']")
    onset = float(re.search(r"i1i3=20@([0-9.]+)-", command).group(1))
    assert onset == pytest.approx(_value(browser, "i1i3-on"), abs=1e-9)
    shown = float(_text(browser, "[data-q='peak']"))
    assert shown == pytest.approx(_cli_peak(command, tmp_path), abs=5e-5)  # the page rounds to 4 decimals
    ARTIFACTS.mkdir(exist_ok=True)
    (ARTIFACTS / "explorer_latency.json").write_text(json.dumps(
        {"key_press_to_new_run_s": latencies, "server": _text(browser, "[data-q='latency']")}, indent=2))


def test_a_preset_loads_its_settings(browser, tmp_path):
    from selenium.webdriver.support.ui import Select

    select = _find(browser, "select", _find(browser, ".bm-preset"))
    Select(select).select_by_visible_text("Fig 5 A: F_oI2 x 3")
    # paper Fig 5 A: I2 alone, 20 Hz for 8 s, F_oI2 x 3 (0.24 N x 3, Table 1)
    _wait(lambda: "--set i2_max_force=0.72" in (_text(browser, "[data-q='command']") or ""), browser, 30, "preset A")
    assert "--pulses i2=20@0-8 --duration 8" in _text(browser, "[data-q='command']")
    Select(select).select_by_visible_text("swallow (I1/I3 early)")
    _wait(lambda: "i2=20@0-4;i1i3=20@1-5" in (_text(browser, "[data-q='command']") or ""), browser, 30, "swallow preset")
    assert _value(browser, "i1i3-on") == 1.0  # the control shows the preset's onset
    assert "retracted" in _text(browser, "[data-q='i1i3']")  # I1/I3 on before the transition retracts (paper Discussion)
    command = _text(browser, "[data-q='command']")
    assert float(_text(browser, "[data-q='peak']")) == pytest.approx(_cli_peak(command, tmp_path), abs=5e-5)


def test_a_timing_map_click_loads_its_cell(browser):
    from selenium.webdriver.common.action_chains import ActionChains

    tabs = browser.execute_script(FIND_ALL_CLASS, "bk-tab")
    next(t for t in tabs if t.text == "timing map").click()
    _find(browser, "button", _find(browser, ".bm-map-button")).click()
    _wait(lambda: _find(browser, "[data-q='map_time']"), browser, 120, "the timing map")
    delay, freq = 3.0, 20.0  # a grid node: delays 0, 0.5, ..., 8 s; frequencies 0, 2, ..., 30 Hz (explorer.model.timing_grid)
    plot, x, y, width, height = browser.execute_script("""
        function views(v, out) { out.push(v); for (const c of (v.child_views || [])) views(c, out); return out; }
        let all = []; for (const v of Object.values(Bokeh.index)) views(v, all);
        const pv = all.find(v => v.model && v.model.name == 'timing_map');
        const r = pv.el.getBoundingClientRect();
        return [pv.el, pv.frame.x_scale.compute(arguments[0]), pv.frame.y_scale.compute(arguments[1]), r.width, r.height];
    """, delay, freq)
    ActionChains(browser).move_to_element_with_offset(plot, int(x - width / 2), int(y - height / 2)).click().perform()
    _wait(lambda: "i2=20@0-4;i1i3=20@3-7" in (_text(browser, "[data-q='command']") or ""), browser, 30, "the cell's run")
    assert "--duration 12" in _text(browser, "[data-q='command']")  # the timing map's 12-s runs (analysis.timing)
    assert _value(browser, "i1i3-on") == delay and _value(browser, "i1i3-hz") == freq
