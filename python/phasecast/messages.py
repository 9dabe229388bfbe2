"""The daemon's messages as typed objects: a forecast with numpy arrays, and its status.

The wire contract is the project's docs/protocol.md; this module decodes it and checks
its shapes, so that a planner indexes arrays by step, channel and joint, never a flat
list by hand.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Mapping, Optional, Sequence, Tuple

import msgpack
import numpy as np

#: The protocol version this client speaks (docs/protocol.md, key `v`).
PROTOCOL_VERSION = 1

FORECAST_TOPIC = "forecast/"
STATUS_TOPIC = "status"


class ProtocolError(ValueError):
    """A message this client cannot read: another protocol version, a missing key, a
    block whose size is not what `n`, `d` and `p` say."""


def unpack(payload: bytes, what: str) -> dict:
    """The msgpack map of `payload`, its protocol version checked."""
    try:
        message = msgpack.unpackb(payload, raw=False)
    except Exception as e:  # msgpack raises several kinds
        raise ProtocolError(f"{what}: not msgpack ({e})") from None
    if not isinstance(message, dict):
        raise ProtocolError(f"{what}: not a map")
    version = message.get("v")
    if version != PROTOCOL_VERSION:
        raise ProtocolError(f"{what} of protocol version {version!r}; this client speaks version {PROTOCOL_VERSION} "
                            "(update the phasecast package to the daemon's release)")
    return message


def _floats(message: dict, key: str, shape: Tuple[int, ...], what: str) -> Optional[np.ndarray]:
    """`key` as a float32 array of `shape` (step-major on the wire), or None when absent."""
    values = message.get(key)
    if values is None:
        return None
    array = np.asarray(values, dtype=np.float32)
    if array.size != int(np.prod(shape)):
        raise ProtocolError(f"{what}: '{key}' holds {array.size} values, expected {' x '.join(map(str, shape))}")
    return array.reshape(shape)


def _need(message: dict, key: str, what: str) -> Any:
    if key not in message:
        raise ProtocolError(f"{what}: no '{key}'")
    return message[key]


@dataclass(frozen=True)
class Forecast:
    """One forecast of one stream (topic `forecast/<stream>`), steps k = 1..n at t + k dt.

    Arrays are numpy, indexed [step - 1, ...]: `mean` and `std` (n, d) in degrees, in the
    model's channel order; the 3D blocks, when the daemon publishes them (its
    `forecast.outputs`): `root_position` and `root_position_std` (n, 3) metres,
    `root_heading` and `root_heading_std` (n,) radians, `position` and `position_std`
    (n, p, 3) metres, and with `position` `position_now` (p, 3): every joint at t, the
    frame's own time. `channels` and `joints` name the columns when the subscriber knows
    them (from the daemon's status).
    """

    stream: str
    seq: int
    t: float
    dt: float
    status: str  #: warming, tracking or lost
    phase: float  #: radians in [0, 2 pi)
    omega: float  #: rad/s; the cycle period is 2 pi / omega
    style: np.ndarray
    mean: np.ndarray
    std: np.ndarray
    observed: Optional[np.ndarray] = None  #: (d,) the frame it follows, degrees, NaN unobserved
    root_position: Optional[np.ndarray] = None
    root_position_std: Optional[np.ndarray] = None
    root_heading: Optional[np.ndarray] = None
    root_heading_std: Optional[np.ndarray] = None
    position: Optional[np.ndarray] = None
    position_std: Optional[np.ndarray] = None
    position_now: Optional[np.ndarray] = None  #: (p, 3) every joint at t (older daemons: None)
    skeleton: Optional[str] = None  #: the skeleton the positions are on, when the frame named one
    channels: Optional[Tuple[str, ...]] = None
    joints: Optional[Tuple[str, ...]] = None

    @property
    def n(self) -> int:
        """Steps."""
        return int(self.mean.shape[0])

    @property
    def d(self) -> int:
        """Channels per step (0 when the daemon publishes no angles)."""
        return int(self.mean.shape[1]) if self.mean.ndim == 2 else 0

    @property
    def p(self) -> int:
        """Joints per step (0 without positions)."""
        block = self.position if self.position is not None else self.position_std
        return int(block.shape[1]) if block is not None else 0

    def t_of(self, step: int) -> float:
        """The time, on the source's clock, that step `step` (1..n) forecasts."""
        if not 1 <= step <= self.n:
            raise IndexError(f"step {step} is not one of 1..{self.n}")
        return self.t + step * self.dt

    def channel(self, name: str) -> Tuple[np.ndarray, np.ndarray]:
        """(mean, std) of channel `name` at every step, degrees, shape (n,)."""
        i = _index(self.channels, name, "channel")
        return self.mean[:, i], self.std[:, i]

    def joint(self, name: str) -> Tuple[np.ndarray, Optional[np.ndarray]]:
        """(position, std) of joint `name` at every step, metres, shape (n, 3); std None
        when the daemon does not publish it."""
        if self.position is None:
            raise KeyError("this forecast carries no positions (the daemon's forecast.outputs)")
        i = _index(self.joints, name, "joint")
        return self.position[:, i, :], None if self.position_std is None else self.position_std[:, i, :]

    @classmethod
    def decode(cls, topic: bytes | str, payload: bytes, channels: Optional[Sequence[str]] = None,
               joints: Optional[Sequence[str]] = None) -> "Forecast":
        """A forecast message of the wire, its shapes checked (ProtocolError otherwise)."""
        topic = topic.decode() if isinstance(topic, bytes) else topic
        what = f"forecast on '{topic}'"
        m = unpack(payload, what)
        stream = _need(m, "stream", what)
        if topic != FORECAST_TOPIC + stream:
            raise ProtocolError(f"{what}: its stream is '{stream}'")
        n, d = int(_need(m, "n", what)), int(_need(m, "d", what))
        p = int(m.get("p", 0))
        skeleton = m.get("skeleton")
        if skeleton is not None:
            joints = None  # the status's `skeletons` names them; the model's do not
        observed = m.get("q")
        return cls(
            stream=stream, seq=int(_need(m, "seq", what)), t=float(_need(m, "t", what)), dt=float(_need(m, "dt", what)),
            status=_need(m, "status", what), phase=float(_need(m, "phase", what)), omega=float(_need(m, "omega", what)),
            style=np.asarray(_need(m, "style", what), dtype=np.float64),
            mean=_floats(m, "mean", (n, d), what), std=_floats(m, "std", (n, d), what),
            observed=None if observed is None else np.asarray(observed, dtype=np.float64),
            root_position=_floats(m, "root_position", (n, 3), what),
            root_position_std=_floats(m, "root_position_std", (n, 3), what),
            root_heading=_floats(m, "root_heading", (n,), what),
            root_heading_std=_floats(m, "root_heading_std", (n,), what),
            position=_floats(m, "position", (n, p, 3), what), position_std=_floats(m, "position_std", (n, p, 3), what),
            position_now=_floats(m, "position_now", (p, 3), what), skeleton=skeleton,
            channels=tuple(channels) if channels is not None and len(channels) == d else None,
            joints=tuple(joints) if joints is not None and len(joints) == p else None)


def _index(names: Optional[Tuple[str, ...]], name: str, kind: str) -> int:
    if names is None:
        raise KeyError(f"no {kind} names yet: they come with the daemon's status (give the Subscriber a control "
                       "endpoint, or wait for the status topic)")
    try:
        return names.index(name)
    except ValueError:
        raise KeyError(f"{kind} '{name}' is not one of the {len(names)} the daemon serves") from None


@dataclass(frozen=True)
class Status:
    """The daemon's status (topic `status`, or a control reply): what it serves and how
    each stream is doing. `raw` holds every key of docs/protocol.md."""

    model: str
    channels: Tuple[str, ...]
    joints: Tuple[str, ...]
    skeletons: Mapping[str, Tuple[str, ...]]
    streams: Mapping[str, Mapping[str, Any]]
    dropped: Mapping[str, int]
    raw: Mapping[str, Any] = field(repr=False)

    @classmethod
    def from_map(cls, m: dict) -> "Status":
        return cls(model=m.get("model", ""), channels=tuple(m.get("channels", ())), joints=tuple(m.get("joints", ())),
                   skeletons={k: tuple(v) for k, v in m.get("skeletons", {}).items()},
                   streams={s["stream"]: s for s in m.get("streams", ())}, dropped=dict(m.get("dropped", {})), raw=m)

    @classmethod
    def decode(cls, payload: bytes) -> "Status":
        return cls.from_map(unpack(payload, "status"))
