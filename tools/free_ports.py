#!/usr/bin/python3
"""Print N free loopback TCP ports (default 1), one line, for scripts that start daemons
beside others: the kernel picks each, and they are free when printed.

Usage: tools/free_ports.py [N]"""
import socket
import sys

sockets = [socket.socket() for _ in range(int(sys.argv[1]) if len(sys.argv) > 1 else 1)]
for s in sockets:
    s.bind(("127.0.0.1", 0))
print(*[s.getsockname()[1] for s in sockets])
