"""What the view's tests share: free loopback ports, a WebSocket client (RFC 6455, enough
for the bridge and for Chromium's DevTools), and a rig of a real phasecastd with
`phasecast view` in front of it, on loopback only, with bounded waits."""
import base64
import json
import os
import socket
import struct
import subprocess
import sys
import tempfile
import time
import urllib.request


def free_ports(n):
    sockets = [socket.socket() for _ in range(n)]
    for s in sockets:
        s.bind(("127.0.0.1", 0))
    ports = [s.getsockname()[1] for s in sockets]
    for s in sockets:
        s.close()
    return ports


class WebSocket:
    """A client of text frames: sends masked (as a client must), reads fragmented ones."""

    def __init__(self, port, path="/ws", timeout_s=10.0):
        self.sock = socket.create_connection(("127.0.0.1", port), timeout=timeout_s)
        key = base64.b64encode(os.urandom(16)).decode()
        self.sock.sendall((f"GET {path} HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nUpgrade: websocket\r\n"
                           f"Connection: Upgrade\r\nSec-WebSocket-Key: {key}\r\nSec-WebSocket-Version: 13\r\n\r\n").encode())
        head = b""
        while b"\r\n\r\n" not in head:
            head += self.sock.recv(1)
        assert head.startswith(b"HTTP/1.1 101"), head

    def _exactly(self, n):
        out = bytearray()
        while len(out) < n:
            chunk = self.sock.recv(n - len(out))
            if not chunk:
                raise ConnectionError("the peer closed the WebSocket")
            out += chunk
        return bytes(out)

    def send(self, text):
        payload, mask = text.encode(), os.urandom(4)
        n = len(payload)
        head = bytes([0x81]) + (bytes([0x80 | n]) if n < 126 else
                                struct.pack(">BH", 0x80 | 126, n) if n < 65536 else struct.pack(">BQ", 0x80 | 127, n))
        self.sock.sendall(head + mask + bytes(b ^ mask[i % 4] for i, b in enumerate(payload)))

    def recv(self):
        """The next message, text or binary, as JSON (None for a control frame)."""
        payload, opcode = b"", None
        while True:
            first, second = self._exactly(2)
            size = second & 0x7F
            if size == 126:
                size = struct.unpack(">H", self._exactly(2))[0]
            elif size == 127:
                size = struct.unpack(">Q", self._exactly(8))[0]
            payload += self._exactly(size)
            opcode = opcode if opcode is not None else first & 0x0F
            if first & 0x80:  # FIN: the last fragment
                return json.loads(payload) if opcode in (1, 2) else None

    def close(self):
        self.sock.close()


def fail(why, *logs):
    for path in logs:
        print(f"--- {path}\n" + open(path, errors="replace").read()[-3000:])
    print("FAIL:", why)
    sys.exit(1)


def http_get(port, path, timeout_s=5.0):
    return urllib.request.urlopen(f"http://127.0.0.1:{port}{path}", timeout=timeout_s).read()


class ViewRig:
    """phasecastd publishing positions, and `phasecast view` serving its page; stopped on exit."""

    def __init__(self, phasecastd, phasecast, steps=5):
        self.phasecastd, self.phasecast, self.steps = phasecastd, phasecast, steps
        self.work = tempfile.mkdtemp()
        self.pose, self.forecast, self.control, self.http = free_ports(4)
        endpoints = (f"pose=tcp://127.0.0.1:{self.pose},forecast=tcp://127.0.0.1:{self.forecast},"
                     f"control=tcp://127.0.0.1:{self.control}")
        self.env = dict(os.environ, PHASECAST_ENDPOINTS=endpoints)
        self.daemon_log = os.path.join(self.work, "daemon.log")
        self.view_log = os.path.join(self.work, "view.log")
        self.processes = []

    def __enter__(self):
        config = os.path.join(self.work, "d.toml")
        open(config, "w").write("[runtime]\nstatus_interval_s = 0.2\n")
        self._start([self.phasecastd, "--config", config, "--outputs", "angles,root,positions,positions_std",
                     "--steps", str(self.steps), "--pose-endpoint", f"tcp://127.0.0.1:{self.pose}",
                     "--forecast-endpoint", f"tcp://127.0.0.1:{self.forecast}",
                     "--control-endpoint", f"tcp://127.0.0.1:{self.control}"], self.daemon_log)
        for _ in range(100):
            if self.run("ctl", "status", "--timeout", "0.2").returncode == 0:
                break
            time.sleep(0.1)
        self._start([self.phasecast, "view", "--http", f"127.0.0.1:{self.http}", "--duration", "120"], self.view_log)
        for _ in range(100):
            try:
                if b"phasecast view" in http_get(self.http, "/", timeout_s=2):
                    return self
            except OSError:
                time.sleep(0.1)
        self.fail("the page is not served")

    def __exit__(self, *_):
        for process in reversed(self.processes):
            process.terminate()
            try:
                process.wait(timeout=10)
            except subprocess.TimeoutExpired:
                process.kill()

    def _start(self, argv, log):
        self.processes.append(subprocess.Popen(argv, env=self.env, stdout=open(log, "w"), stderr=subprocess.STDOUT))
        return self.processes[-1]

    def run(self, *args, **kwargs):
        return subprocess.run([self.phasecast, *args], env=self.env, capture_output=True, **kwargs)

    def replay(self, recording, stream):
        """`phasecast replay` of a recording, in real time, in the background."""
        return self._start([self.phasecast, "replay", "--stream", stream, recording],
                           os.path.join(self.work, "replay.log"))

    def stats(self):
        return json.loads(http_get(self.http, "/stats"))

    def fail(self, why):
        fail(why, self.view_log, self.daemon_log)
