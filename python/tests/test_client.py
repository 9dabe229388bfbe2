"""The phasecast package against a real phasecastd: forecasts as typed arrays, frames by
name, control with timeouts, asyncio, and a subscriber that outlives a daemon restart."""
import asyncio
import math
import os
import pathlib
import shutil
import subprocess
import sys
import time

import msgpack
import numpy as np
import pytest

import phasecast
from conftest import ROOT, Daemon


def walk(source: phasecast.Source, channels, frames: int, rate_hz: float = 60.0, t0: float = 0.0):
    """`frames` frames of a swinging leg, the body root walking along +Z at 1.3 m/s."""
    for i in range(frames):
        t = t0 + i / rate_hz
        q = {name: 0.0 for name in channels}
        q["rfemur.rx"] = -20.0 * math.sin(2 * math.pi * t)
        q["rtibia.rx"] = 30.0 + 25.0 * math.sin(2 * math.pi * t + 1.0)
        source.send(q, t=t, root=((0.0, 0.95, 1.3 * t), (0.0, 0.0, 0.0, 1.0)))
        time.sleep(1 / rate_hz / 4)


def forecasts(subscriber: phasecast.Subscriber, count: int, timeout_s: float = 10.0):
    out, deadline = [], time.monotonic() + timeout_s
    while len(out) < count and time.monotonic() < deadline:
        m = subscriber.recv(timeout_s=0.5)
        if isinstance(m, phasecast.Forecast):
            out.append(m)
    return out


def test_forecasts_are_typed_arrays_with_lookup_by_channel_and_joint(daemon):
    status = phasecast.Control(daemon.control).status()
    assert len(status.channels) == 56 and "rtibia.rx" in status.channels
    assert len(status.joints) == 38 and status.joints[0] == "root"
    with phasecast.Subscriber(daemon.forecast, streams=["walker"], control=daemon.control) as sub, \
            phasecast.Source(daemon.pose, "walker") as src:
        walk(src, status.channels, 90)
        got = forecasts(sub, 90)
    assert len(got) == 90, "a forecast for every frame"
    f = got[-1]
    assert (f.stream, f.seq) == ("walker", 89)
    assert (f.n, f.d, f.p) == (5, 56, 38)
    assert f.mean.shape == f.std.shape == (5, 56) and f.mean.dtype == np.float32
    assert f.position.shape == f.position_std.shape == (5, 38, 3)
    # Now, the frame's own pose: its body root where the frame put it.
    assert f.position_now.shape == (38, 3)
    assert f.position_now[0] == pytest.approx([0.0, 0.95, 1.3 * 89 / 60], abs=1e-5)
    assert f.root_position.shape == (5, 3) and f.root_heading.shape == (5,)
    assert f.status in ("warming", "tracking", "lost")
    assert f.t_of(5) == pytest.approx(f.t + 0.5)
    with pytest.raises(IndexError):
        f.t_of(6)
    knee, knee_sd = f.channel("rtibia.rx")
    i = status.channels.index("rtibia.rx")
    assert np.array_equal(knee, f.mean[:, i]) and np.array_equal(knee_sd, f.std[:, i])
    assert f.observed[i] == pytest.approx(30.0 + 25.0 * math.sin(2 * math.pi * 89 / 60 + 1.0))
    hand, hand_sd = f.joint("rhand")
    assert hand.shape == (5, 3) and np.all(hand_sd > 0)
    # Walking along +Z: the root is ahead of the latest frame's, 1.3 m/s x 0.5 s or so.
    assert f.root_position[-1, 2] > 1.3 * 89 / 60
    with pytest.raises(KeyError, match="'nose' is not one of the 38"):
        f.joint("nose")


def test_status_messages_only_when_asked_and_streams_matched_exactly(daemon):
    with phasecast.Subscriber(daemon.forecast, streams=["w"], status=True, ask_names=False) as sub, \
            phasecast.Source(daemon.pose, "walker2") as other, phasecast.Source(daemon.pose, "w") as mine:
        status = None
        deadline = time.monotonic() + 5
        while status is None and time.monotonic() < deadline:
            m = sub.recv(timeout_s=0.5)
            status = m if isinstance(m, phasecast.Status) else None
        assert status is not None and len(status.channels) == 56, "the status topic, once a second"
        names = status.channels
        walk(other, names, 10)
        walk(mine, names, 10)
        got = forecasts(sub, 10, timeout_s=5)
        assert {f.stream for f in got} == {"w"}, "'w' is not a prefix of 'walker2' here"
        assert got[-1].channels == names, "the names came with the status"
    with phasecast.Subscriber(daemon.forecast, control=daemon.control) as quiet:
        deadline = time.monotonic() + 1.5
        while time.monotonic() < deadline:
            assert not isinstance(quiet.recv(timeout_s=0.3), phasecast.Status)


def test_a_source_sends_by_name_keeps_seq_and_t_increasing_and_refuses_bad_frames(daemon):
    channels = phasecast.Control(daemon.control).status().channels
    with phasecast.Subscriber(daemon.forecast, streams=["named"], control=daemon.control) as sub, \
            phasecast.Source(daemon.pose, "named") as src:
        assert src.send({"rtibia.rx": 30.0, "rfemur.rx": -10.0}, t=0.0) == 0
        assert src.send({"rtibia.rx": 31.0, "rfemur.rx": -11.0}, t=1 / 60) == 1
        with pytest.raises(ValueError, match="does not increase"):
            src.send({"rtibia.rx": 31.0}, t=1 / 60)
        with pytest.raises(ValueError, match="infinite"):
            src.send({"rtibia.rx": math.inf}, t=2 / 60)
        with pytest.raises(ValueError, match="3 values for 2 channel names"):
            src.send([1.0, 2.0, 3.0], t=2 / 60, channels=["rtibia.rx", "rfemur.rx"])
        assert src.send(np.zeros(len(channels)), t=2 / 60) == 2, "an array in the model's order"
        got = forecasts(sub, 3, timeout_s=5)
    assert [f.seq for f in got] == [0, 1, 2]
    q = got[1].observed
    assert q[channels.index("rtibia.rx")] == 31.0 and q[channels.index("rfemur.rx")] == -11.0
    assert np.isnan(q[channels.index("lhumerus.rz")]), "a channel not named is unobserved"
    with pytest.raises(ValueError, match="not"):
        phasecast.Source(daemon.pose, "a stream")


def test_control_resets_reloads_and_times_out(daemon):
    with phasecast.Control(daemon.control) as c, phasecast.Source(daemon.pose, "gone") as src:
        src.send({"rtibia.rx": 1.0}, t=0.0)
        deadline = time.monotonic() + 5
        while "gone" not in c.status().streams and time.monotonic() < deadline:
            time.sleep(0.05)
        assert c.reset("gone") is True
        assert c.reset("gone") is False
        assert c.reload().endswith("default.pcm")
        with pytest.raises(phasecast.ControlError, match="reload"):
            c.reload(model="no-such.pcm")
    started = time.monotonic()
    with pytest.raises(TimeoutError, match="does not answer"):
        phasecast.Control("tcp://127.0.0.1:9", timeout_s=0.3).status()
    assert time.monotonic() - started < 2


def test_another_protocol_version_is_a_clear_error():
    payload = msgpack.packb({"v": 2, "stream": "s", "seq": 1})
    with pytest.raises(phasecast.ProtocolError, match="protocol version 2; this client speaks version 1"):
        phasecast.Forecast.decode(b"forecast/s", payload)
    with pytest.raises(phasecast.ProtocolError, match="'mean' holds 3 values, expected 2 x 2"):
        phasecast.Forecast.decode(b"forecast/s", msgpack.packb(
            {"v": 1, "stream": "s", "seq": 1, "t": 0.0, "dt": 0.1, "n": 2, "d": 2, "mean": [1, 2, 3], "std": [1] * 4,
             "phase": 0.0, "omega": 6.0, "style": [1.0], "status": "tracking"}))


def test_asyncio_iterates_the_forecasts(daemon):
    channels = phasecast.Control(daemon.control).status().channels

    async def main():
        sub = phasecast.AsyncSubscriber(daemon.forecast, streams=["aio"], control=daemon.control)
        with phasecast.Source(daemon.pose, "aio") as src:
            walk(src, channels, 5)
            got = []
            async for f in sub:
                got.append(f)
                if len(got) == 5:
                    break
        sub.close()
        return got

    got = asyncio.run(asyncio.wait_for(main(), 10))
    assert [f.seq for f in got] == [0, 1, 2, 3, 4]


def test_a_subscriber_gets_forecasts_again_after_the_daemon_restarts(tmp_path):
    first = Daemon(tmp_path)
    channels = phasecast.Control(first.control).status().channels
    sub = phasecast.Subscriber(first.forecast, streams=["again"], control=first.control)
    with phasecast.Source(first.pose, "again") as src:
        walk(src, channels, 5)
        assert len(forecasts(sub, 5, timeout_s=5)) == 5
    first.stop()
    second = Daemon(tmp_path, ports=first.ports)
    try:
        # Forecasts published before the subscriber is back (its retries back off to 2 s)
        # are not for it: it gets those after, with no call of the caller's.
        got, seq, deadline = [], 0, time.monotonic() + 8
        with phasecast.Source(second.pose, "again") as src:
            while len(got) < 5 and time.monotonic() < deadline:
                src.send({"rtibia.rx": 30.0}, t=seq / 60)
                seq += 1
                m = sub.recv(timeout_s=0.1)
                if isinstance(m, phasecast.Forecast):
                    got.append(m)
        assert len(got) == 5, "the same subscriber, reconnected by itself"
        assert [f.seq for f in got] == list(range(got[0].seq, got[0].seq + 5))
    finally:
        sub.close()
        second.stop()


def test_the_planner_example_stops_as_the_predicted_hand_comes_near(daemon):
    channels = phasecast.Control(daemon.control).status().channels
    script = ROOT / "python" / "examples" / "keep_distance.py"
    env = dict(os.environ, PYTHONPATH=str(script.parents[1]))
    # The frames' arms are out to the side (their angles at 0): the right hand passes 0.75 m
    # to the right of the root, at shoulder height; the robot stands in its way.
    planner = subprocess.Popen([sys.executable, str(script), "planner", "--robot", "-0.75", "1.35", "2.0", "--count", "150",
                                "--forecast-endpoint", daemon.forecast, "--control-endpoint", daemon.control, "--timeout", "10"],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    time.sleep(1.0)  # its subscription up
    with phasecast.Source(daemon.pose, "planner") as src:
        walk(src, channels, 150)  # the root from z = 0 to 3.2 m, past the robot at z = 2 m
    out, err = planner.communicate(timeout=30)
    assert planner.returncode == 0, err
    actions = [line.split(":")[1].split()[0] for line in out.splitlines()]
    assert len(actions) == 150 and set(actions) <= {"go", "slow", "stop"}, out
    assert actions[0] == "go", "2 m away: the hand cannot come near in 0.5 s"
    assert "stop" in actions and actions.index("slow") < actions.index("stop"), "slow first, then stop"


def test_pip_installs_the_package_into_a_venv_of_the_system_packages(tmp_path):
    source = tmp_path / "python"  # a copy: the build leaves its files beside setup.py
    shutil.copytree(ROOT / "python", source, ignore=shutil.ignore_patterns("__pycache__", "build", "*.egg-info"))
    venv = tmp_path / "venv"
    subprocess.run(["/usr/bin/python3", "-m", "venv", "--system-site-packages", str(venv)], check=True)
    pip = subprocess.run([str(venv / "bin" / "pip"), "install", "--no-index", str(source)], capture_output=True, text=True,
                         timeout=120)
    assert pip.returncode == 0, pip.stdout + pip.stderr
    out = subprocess.run([str(venv / "bin" / "python"), "-c", "import phasecast; print(phasecast.__file__)"],
                         capture_output=True, text=True, cwd=tmp_path, env={"PATH": "/usr/bin:/bin"}, check=True)
    assert out.stdout.startswith(str(venv)), out.stdout


def test_the_file_source_example_streams_an_amc_take_by_name(daemon):
    data = pathlib.Path(os.environ.get("PHASECAST_DATA", ROOT.parent / "shared" / "data")) / "cmu"
    amc = data / "02" / "02_01.amc"
    if not amc.exists():
        pytest.skip(f"no CMU data at {data} (set PHASECAST_DATA)")
    script = ROOT / "python" / "examples" / "stream_file.py"
    run = subprocess.run([sys.executable, str(script), str(amc), "--stream", "amc", "--speed", "4",
                          "--pose-endpoint", daemon.pose, "--control-endpoint", daemon.control],
                         capture_output=True, text=True, timeout=60, env=dict(os.environ, PYTHONPATH=str(ROOT / "python")))
    assert run.returncode == 0, run.stderr
    assert "343 frames at 120 Hz; sending 56 of the model's 56 channels" in run.stdout, run.stdout
    with phasecast.Control(daemon.control) as c:
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline:
            stream = c.status().streams.get("amc")
            if stream and stream["frames"] == 343:
                break
            time.sleep(0.1)
    assert stream and stream["frames"] == 343 and stream["dropped"] == 0, stream
    assert stream["forecasts"] == 343


def test_the_readme_quick_start_prints_the_knee_forecast(daemon):
    """The README's three lines, as written, with PHASECAST_ENDPOINTS pointing at the daemon."""
    readme = (ROOT / "README.md").read_text()
    snippet = readme.split("```python\n", 1)[1].split("```", 1)[0]
    assert snippet.count("\n") == 3 and "phasecast.Subscriber" in snippet, snippet
    env = dict(os.environ, PYTHONPATH=str(ROOT / "python"),
               PHASECAST_ENDPOINTS=f"pose={daemon.pose},forecast={daemon.forecast},control={daemon.control}")
    reader = subprocess.Popen([sys.executable, "-c", snippet], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                              env=env)
    try:
        time.sleep(1.0)  # its subscription up
        with phasecast.Source(daemon.pose, "walker") as src:
            walk(src, phasecast.Control(daemon.control).status().channels, 30)
        time.sleep(1.0)
    finally:
        reader.terminate()
    out, err = reader.communicate(timeout=10)
    lines = [line for line in out.splitlines() if "knee at +0.5 s:" in line]
    assert len(lines) >= 20, out + err
