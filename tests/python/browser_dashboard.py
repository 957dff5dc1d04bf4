"""Opens the page `convey-dashboard --web` serves in headless Chromium (selenium).

Checks, in a real browser with software rendering: the page loads the viewer, its
canvas shows, the console says the viewer streams from the dashboard's gRPC endpoint,
the viewer holds a recording with a timeline. Then it prints `streaming` and waits
for a line on stdin naming a time on that timeline (ns; the test drives the cell
meanwhile), waits until the viewer has reached it (the stream is live and the viewer
keeps up), saves a screenshot and prints one JSON line.

Usage: browser_dashboard.py PAGE_URL GRPC_PORT SCREENSHOT.png
Requests to outside hosts (fonts, telemetry) fail offline; they are ignored.
"""
import json
import os
import sys
import time

from selenium import webdriver
from selenium.webdriver.chrome.options import Options
from selenium.webdriver.chrome.service import Service
from selenium.webdriver.common.by import By

page, grpc_port, screenshot = sys.argv[1], sys.argv[2], sys.argv[3]
LOAD_LIMIT = 180.0  # seconds: the wasm compiles slowly on a busy 2-core machine
REACH_LIMIT = 240.0  # seconds for the viewer to catch up with the asked time: it replays the
# whole run from the start, at about a third of real time when swiftshader shares the
# two cores with the rest of CI (41 s of a 55 s backlog in 120 s, seen once)


def fail(why, console):
    print(f"FAILED: {why}", file=sys.stderr)
    for line in console[-40:]:
        print(f"  console: {line[:300]}", file=sys.stderr)
    sys.exit(1)


options = Options()
for arg in [
    "--headless=new",
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
    "--no-sandbox",  # CI runs as root
    "--disable-dev-shm-usage",
    "--window-size=1280,800",
]:
    options.add_argument(arg)
options.binary_location = os.environ.get("CHROMIUM", "/usr/bin/chromium")
options.set_capability("goog:loggingPrefs", {"browser": "ALL"})
driver = webdriver.Chrome(
    options=options,
    service=Service(os.environ.get("CHROMEDRIVER", "/usr/bin/chromedriver")),
)
# The viewer's JS handle answers what it holds (recording, timeline, range), but the
# page hands `undefined` to `window._handle` (its start promise resolves to nothing),
# so keep the handle the page starts instead.
driver.execute_cdp_cmd(
    "Page.addScriptToEvaluateOnNewDocument",
    {
        "source": """
        const keep = setInterval(() => {
            if (typeof wasm_bindgen === 'undefined' || !wasm_bindgen.WebHandle) return;
            clearInterval(keep);
            const start = wasm_bindgen.WebHandle.prototype.start;
            wasm_bindgen.WebHandle.prototype.start = function (canvas) {
                window.__viewer = this;
                return start.call(this, canvas);
            };
        }, 5);
        """
    },
)
console = []
try:
    started = time.monotonic()
    driver.get(page)
    streaming = None
    while streaming is None:
        if time.monotonic() - started > LOAD_LIMIT:
            fail(f"no stream from port {grpc_port} after {LOAD_LIMIT:.0f} s", console)
        time.sleep(0.5)
        console += [entry["message"] for entry in driver.get_log("browser")]
        streaming = next(
            (
                line
                for line in console
                if "Streaming messages from gRPC endpoint" in line
                and f"port: {grpc_port}" in line
            ),
            None,
        )
    load_seconds = time.monotonic() - started
    canvases = driver.find_elements(By.ID, "the_canvas_id")
    if not canvases or not canvases[0].is_displayed():
        fail("the viewer's canvas is not shown", console)
    canvas = canvases[0].size
    if canvas["width"] < 400 or canvas["height"] < 300:
        fail(f"the canvas is {canvas}", console)

    def timeline():
        """The active recording, its timeline and that timeline's range."""
        return driver.execute_script(
            """
            const h = window.__viewer;
            if (!h) return null;
            const rid = h.get_active_recording_id();
            if (!rid) return null;
            const name = h.get_active_timeline(rid);
            if (!name) return null;
            const range = h.get_timeline_time_range(rid, name);
            // A timeline is named before it holds data: no range yet.
            if (!range) return null;
            return {recording: rid, timeline: name, min: range.min, max: range.max};
            """
        )

    first = None
    while first is None:
        if time.monotonic() - started > LOAD_LIMIT:
            fail("the viewer holds no recording with a timeline", console)
        time.sleep(0.5)
        first = timeline()
    print("streaming", flush=True)
    target = int(sys.stdin.readline())
    asked = time.monotonic()
    second = timeline()
    while second is None or second["max"] < target:
        if time.monotonic() - asked > REACH_LIMIT:
            fail(f"the viewer did not reach {target} ns: {first} then {second}", console)
        time.sleep(0.5)
        second = timeline()
    reach_seconds = time.monotonic() - asked
    if second["recording"] != first["recording"]:
        fail(f"the recording changed: {first} then {second}", console)
    driver.save_screenshot(screenshot)
    console += [entry["message"] for entry in driver.get_log("browser")]
    panics = [line for line in console if "panicked" in line]
    if panics:
        fail(f"the viewer panicked: {panics[0][:300]}", console)
    print(
        json.dumps(
            {
                "load_seconds": round(load_seconds, 1),
                "reach_seconds": round(reach_seconds, 1),
                "canvas": canvas,
                "first": first,
                "second": second,
                "screenshot": screenshot,
            }
        ),
        flush=True,
    )
finally:
    driver.quit()
