#!/usr/bin/python3
"""`phasecast view` against a real phasecastd while `phasecast replay` streams a walk: the
page and three.js are served, and a WebSocket client (viewkit's, on the standard library's
sockets) gets the skeleton and then states whose stream carries positions and ghosts,
while a second client that reads nothing costs it nothing. /stats reports both.

Usage: test_view.py PHASECASTD PHASECAST SOURCE_DIR
"""
import json
import os
import sys
import time

from viewkit import ViewRig, WebSocket, http_get


def main():
    phasecastd, phasecast, source = sys.argv[1:4]
    with ViewRig(phasecastd, phasecast) as rig:
        three = http_get(rig.http, "/three.min.js")
        if b"THREE" not in three[:20000] or len(three) < 100000:
            rig.fail(f"three.js is not served ({len(three)} bytes)")
        fast, slow = WebSocket(rig.http), WebSocket(rig.http)
        skeleton = fast.recv()
        if skeleton.get("type") != "skeleton" or len(skeleton["joints"]) != len(skeleton["parents"]) or not skeleton["joints"]:
            rig.fail(f"the first message is not the skeleton: {str(skeleton)[:200]}")
        walk = os.path.join(rig.work, "walk.rec")
        rig.run("synth", "--model", os.path.join(source, "config", "default.pcm"), "--out", walk, "--duration", "3",
                check=True)
        replay = rig.replay(walk, "walker")
        states, last = 0, None
        deadline = time.time() + 20
        while time.time() < deadline and (last is None or not last["streams"] or not last["streams"][0]["ghosts"]
                                          or states < 30):
            message = fast.recv()
            if message and message.get("type") == "state":
                states, last = states + 1, message
        replay.wait(timeout=30)
        if last is None or not last["streams"]:
            rig.fail("no state with a stream came")
        s = last["streams"][0]
        p = len(skeleton["joints"])
        if s["stream"] != "walker" or len(s["now_mm"]) != 3 * p or len(s["ghosts"]) != 5 or len(s["sd_mm"]) != 3 * p:
            rig.fail(f"the state lacks its blocks: {json.dumps(s)[:400]}")
        if s["status"] not in ("warming", "tracking", "lost") or s["period_s"] <= 0:
            rig.fail(f"the state's status or period: {s['status']} {s['period_s']}")
        browsers = sorted(rig.stats()["browsers"], key=lambda b: b["sent"])
        if len(browsers) != 2:
            rig.fail(f"/stats: {browsers}")
        print(f"OK: {states} states read; the browsers were sent {[b['sent'] for b in browsers]} states, "
              f"dropped {[b['dropped'] for b in browsers]}")
        slow.close()
        fast.close()


if __name__ == "__main__":
    main()
