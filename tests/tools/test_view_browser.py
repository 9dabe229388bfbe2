#!/usr/bin/python3
"""The view in a real browser: headless Chromium opens `phasecast view`'s page while
`phasecast replay` streams a synthetic walk that turns into a run through a real
phasecastd. Through Chromium's DevTools protocol the test reads what the page counted,
the status changes it drew, and a screenshot, and checks that:
  - the page received and drew states, reported its counters to the bridge (/stats), and
    drew each less than a second after the bridge built it (it never queues), holding no
    more than its two-state play-out buffer;
  - the badge's colour changed at the switch (tracking's green before, another after);
  - the skeleton's colour lies where the page put the bones, and the horizon ghost's where
    it put the ghost (screen boxes the page computes with its own camera).
The screenshot is left at OUT_PNG (the README's picture is one of these).
Exits 77 (ctest: skipped) when Chromium is not installed.

Usage: test_view_browser.py PHASECASTD PHASECAST SOURCE_DIR OUT_PNG
"""
import base64
import io
import json
import os
import shutil
import subprocess
import sys
import time
import urllib.request

from viewkit import ViewRig, WebSocket, free_ports

RATE_HZ = 60              # the shipped model's, so the synthetic stream's
SWITCH_S, DURATION_S = 4.0, 8.0
TRACKING_RGB = "rgb(34, 197, 94)"  # .status.tracking in tools/view/index.html


class Chromium:
    """Headless Chromium on one page, driven over its DevTools WebSocket."""

    def __init__(self, exe, url, work, size=(1280, 800)):
        self.port = free_ports(1)[0]
        # SwiftShader: WebGL in software, as on a machine without a GPU (without
        # --enable-unsafe-swiftshader this Chromium draws no WebGL at all).
        argv = [exe, "--headless", "--no-sandbox", "--disable-gpu", "--use-gl=swiftshader", "--enable-unsafe-swiftshader",
                f"--window-size={size[0]},{size[1]}", "--force-device-scale-factor=1", "--hide-scrollbars",
                "--no-first-run", "--mute-audio", f"--user-data-dir={work}/chromium",
                f"--remote-debugging-port={self.port}", url]
        self.log = os.path.join(work, "chromium.log")
        self.process = subprocess.Popen(argv, stdout=open(self.log, "w"), stderr=subprocess.STDOUT)
        self.socket, self.next_id = None, 0
        for _ in range(150):  # its DevTools endpoint, then the page's target (bounded: 15 s)
            try:
                targets = json.loads(urllib.request.urlopen(f"http://127.0.0.1:{self.port}/json/list", timeout=1).read())
                page = next(t for t in targets if t["type"] == "page" and t["url"].startswith(url))
                self.socket = WebSocket(self.port, page["webSocketDebuggerUrl"].split(str(self.port), 1)[1], 30.0)
                return
            except (OSError, StopIteration, ValueError):
                time.sleep(0.1)
        raise RuntimeError(f"Chromium's DevTools did not answer on port {self.port} (log: {self.log})")

    def call(self, method, **params):
        self.next_id += 1
        self.socket.send(json.dumps({"id": self.next_id, "method": method, "params": params}))
        while True:  # events have no id
            reply = self.socket.recv()
            if reply and reply.get("id") == self.next_id:
                if "error" in reply:
                    raise RuntimeError(f"{method}: {reply['error']}")
                return reply["result"]

    def evaluate(self, expression):
        result = self.call("Runtime.evaluate", expression=expression, returnByValue=True)
        if "exceptionDetails" in result:
            raise RuntimeError(f"{expression}: {result['exceptionDetails']}")
        return result["result"].get("value")

    def screenshot_png(self):
        return base64.b64decode(self.call("Page.captureScreenshot", format="png")["data"])

    def close(self):
        if self.socket:
            self.socket.close()
        self.process.terminate()
        try:
            self.process.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.process.kill()


def wait_for(browser, expression, timeout_s, what, rig):
    deadline = time.time() + timeout_s
    while time.time() < deadline:
        value = browser.evaluate(expression)
        if value:
            return value
        time.sleep(0.1)
    rig.fail(f"{what}: `{expression}` stayed false for {timeout_s} s")


def colour_masks(png):
    """Pixels of the skeleton's green (0x33ff66) and of the horizon ghost's magenta (0xff33cc)."""
    import matplotlib.image  # Debian's python3-matplotlib, which the plots use too
    rgb = matplotlib.image.imread(io.BytesIO(png))[..., :3]
    r, g, b = rgb[..., 0], rgb[..., 1], rgb[..., 2]
    return (g > 0.6) & (r < 0.4) & (b < 0.65), (r > 0.6) & (b > 0.45) & (g < 0.35)


def count_in(mask, box, margin=4):
    left, top, right, bottom = (int(box[0]) - margin, int(box[1]) - margin, int(box[2]) + margin, int(box[3]) + margin)
    return int(mask[max(0, top):max(0, bottom), max(0, left):max(0, right)].sum())


def check_status_change(transitions, rig):
    """Tracking (green) during the walk, then another status, with another colour, within
    1.5 s of the switch."""
    switch_seq = int(SWITCH_S * RATE_HZ)
    before = [t for t in transitions if t["seq"] < switch_seq and t["status"] == "tracking"]
    after = [t for t in transitions if switch_seq <= t["seq"] <= switch_seq + 1.5 * RATE_HZ and t["status"] != "tracking"]
    if not before or before[-1]["colour"] != TRACKING_RGB:
        rig.fail(f"the walk was not drawn as tracking in {TRACKING_RGB}: {transitions}")
    if not after or after[0]["colour"] == TRACKING_RGB:
        rig.fail(f"the badge did not change colour within 1.5 s of the switch at seq {switch_seq}: {transitions}")
    return before[-1], after[0]


def check_pixels(png, regions, rig):
    green, magenta = colour_masks(png)
    scene = (slice(0, regions["canvas"][1]), slice(0, regions["canvas"][0]))  # the panel's own greens are not bones
    green_in, green_all = count_in(green, regions["now"]), int(green[scene].sum())
    magenta_in = count_in(magenta, regions["ghost"])
    if green_in < 40 or green_in < 0.8 * green_all:
        rig.fail(f"the skeleton: {green_in} of {green_all} green pixels in its box {regions['now']}")
    if magenta_in < 40:
        rig.fail(f"the ghost: {magenta_in} magenta pixels in its box {regions['ghost']}")
    return green_in, green_all, magenta_in


def main():
    phasecastd, phasecast, source, out_png = sys.argv[1:5]
    exe = shutil.which("chromium") or shutil.which("chromium-browser")
    if exe is None:
        print("SKIP: Chromium is not installed (tools/setup.sh deps installs Debian's chromium)")
        sys.exit(77)
    with ViewRig(phasecastd, phasecast, steps=30) as rig:
        walk_run = os.path.join(rig.work, "walk-run.rec")
        rig.run("synth", "--model", os.path.join(source, "config", "default.pcm"), "--style", "08_02",
                "--switch-at", str(SWITCH_S), "--switch-style", "35_20", "--duration", str(DURATION_S),
                "--out", walk_run, check=True)
        browser = Chromium(exe, f"http://127.0.0.1:{rig.http}/", rig.work)
        try:
            wait_for(browser, "window.phasecastView && phasecastView.ready()", 20, "the bones from the bridge", rig)
            replay = rig.replay(walk_run, "walker")
            run_seq = int((SWITCH_S + 2.5) * RATE_HZ)  # 2.5 s into the run
            wait_for(browser, f"(phasecastView.regions() || {{}}).seq >= {run_seq}", DURATION_S + 20, "the run", rig)
            lag_ms = browser.evaluate("phasecastView.counters.lag_ms")  # the last second's, while states arrive
            browser.evaluate("phasecastView.pause(true)")
            time.sleep(0.3)  # a frame drawn with the paused scene
            regions = browser.evaluate("phasecastView.regions()")
            png = browser.screenshot_png()
            open(out_png, "wb").write(png)
            browser.evaluate("phasecastView.pause(false)")
            replay.wait(timeout=30)
            time.sleep(1.2)  # the page reports its counters every second
            counters = browser.evaluate("phasecastView.counters")
            transitions = browser.evaluate("phasecastView.transitions()").get("walker", [])
            reported = [b.get("page", {}) for b in rig.stats()["browsers"]]
        finally:
            browser.close()
        walked, switched = check_status_change(transitions, rig)
        green_in, green_all, magenta_in = check_pixels(png, regions, rig)
        if counters["drawn"] < 60 or not any(p.get("received", 0) > 0 for p in reported):
            rig.fail(f"the page's counters {counters}, as the bridge has them: {reported}")
        waiting = counters["received"] - counters["drawn"] - counters["skipped"]
        if not 0 <= waiting <= 2:  # the page's play-out buffer holds two states at most
            rig.fail(f"the page holds {waiting} states neither drawn nor skipped: {counters}")
        if not 0 <= lag_ms < 1000:  # a page that queued states would be seconds behind by now
            rig.fail(f"a state drawn {lag_ms} ms after the bridge built it")
        print(f"OK: the page received {counters['received']} states, drew {counters['drawn']} and skipped {counters['skipped']} ({counters['fps']} "
              f"frames/s at the end, {lag_ms} ms behind at most in the run); the badge went {walked['status']} {walked['colour']} at seq {walked['seq']} -> "
              f"{switched['status']} {switched['colour']} at seq {switched['seq']} (switch at "
              f"{int(SWITCH_S * RATE_HZ)}); {green_in} of {green_all} skeleton pixels in its box {regions['now']}, "
              f"{magenta_in} ghost pixels in its box {regions['ghost']}; screenshot {out_png}")


if __name__ == "__main__":
    main()
