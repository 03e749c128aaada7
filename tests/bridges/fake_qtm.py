"""A FAKE Qualisys Track Manager RT server for the tests: the real protocol, made-up bodies.

It speaks the little-endian QTM RT protocol (version 1.25 framing) well enough for the
unmodified qtm-rt client and therefore for ``ltl-fleet mocap-qualisys``:

* every packet is ``<uint32 size incl. header><uint32 type>`` + payload, little-endian;
  command strings, errors and XML are NUL-terminated;
* on connect it sends the welcome string ``QTM RT Interface connected``;
* ``version X`` -> ``Version set to X``; ``qtmversion``; ``byteorder``; ``getstate`` -> an
  event packet;
* ``getparameters 6d`` -> ``<QTM_Parameters_Ver_1.25><The_6D><Body><Name>...`` XML;
* ``streamframes <frames> 6d`` -> data packets at ``rate`` Hz: header ``<int64 timestamp us,
  uint32 frame, uint32 1 component>``, component ``<uint32 size, uint32 5 (6D)>``,
  ``<int32 bodies, int16 2D drop rate, int16 out of sync>`` and per body ``3 float32``
  position [mm] + ``9 float32`` rotation matrix **column-major** (NaN when untracked);
  ``streamframes stop`` stops; without a running measurement it answers "no more data";
* anything else -> an error packet.

Bodies move as scripted by `FakeBody.motion` (time [s] since the server was created ->
``(x_mm, y_mm, z_mm, yaw_rad)`` or None for a dropout). `FakeQtm.stop_server` makes QTM go
away (listener closed, clients dropped); `FakeQtm.restart` brings it back on the same port;
`FakeQtm.send_event` sends a QTM event (e.g. a new measurement started).
It runs its own asyncio loop in a daemon thread so tests drive it from plain code.
"""

from __future__ import annotations

import asyncio
import math
import struct
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from xml.sax.saxutils import escape

__all__ = ["FakeBody", "FakeQtm", "rotation_column_major"]

_HEADER = struct.Struct("<II")
_ERROR, _COMMAND, _XML, _DATA, _NO_MORE_DATA, _EVENT = 0, 1, 2, 3, 4, 6
_COMPONENT_6D = 5
_NAN = float("nan")

Motion = Callable[[float], "tuple[float, float, float, float] | None"]


def rotation_column_major(yaw: float, pitch: float = 0.0, roll: float = 0.0) -> tuple[float, ...]:
    """``R = Rz(yaw) Ry(pitch) Rx(roll)`` as QTM sends it: 9 floats, column by column."""
    cy, sy = math.cos(yaw), math.sin(yaw)
    cp, sp = math.cos(pitch), math.sin(pitch)
    cr, sr = math.cos(roll), math.sin(roll)
    r = (
        (cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr),
        (sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr),
        (-sp, cp * sr, cp * cr),
    )
    return tuple(r[row][col] for col in range(3) for row in range(3))


@dataclass
class FakeBody:
    """A rigid body of the fake QTM: name, scripted motion, tilt and Enabled flag."""

    name: str
    motion: Motion
    pitch: float = 0.0
    roll: float = 0.0
    enabled: bool = True

    def sample(self, t: float) -> tuple[tuple[float, float, float], tuple[float, ...]]:
        pose = self.motion(t)
        if pose is None:
            return (_NAN, _NAN, _NAN), (_NAN,) * 9
        x, y, z, yaw = pose
        return (x, y, z), rotation_column_major(yaw, self.pitch, self.roll)


def _packet(kind: int, payload: bytes) -> bytes:
    return _HEADER.pack(_HEADER.size + len(payload), kind) + payload


def _text(kind: int, text: str) -> bytes:
    return _packet(kind, text.encode() + b"\0")


def six_d_xml(bodies: list[FakeBody]) -> str:
    """The ``getparameters 6d`` answer, in QTM 2019+ (protocol 1.21+) layout."""
    parts = ["<QTM_Parameters_Ver_1.25>", "<The_6D>"]
    for body in bodies:
        parts += [
            "<Body>",
            f"<Name>{escape(body.name)}</Name>",
            f"<Enabled>{'true' if body.enabled else 'false'}</Enabled>",
            '<Color R="255" G="0" B="0"/>',
            "<MaximumResidual>10.000000</MaximumResidual>",
            "<MinimumMarkersInBody>3</MinimumMarkersInBody>",
            "<BoneLengthTolerance>5.000000</BoneLengthTolerance>",
            '<Filter Preset="No filter"/>',
            "<Points>",
            '<Point X="100.0" Y="0.0" Z="0.0" Virtual="0" PhysicalId="0" Name="m1"/>',
            '<Point X="0.0" Y="80.0" Z="0.0" Virtual="0" PhysicalId="0" Name="m2"/>',
            '<Point X="-60.0" Y="-40.0" Z="20.0" Virtual="0" PhysicalId="0" Name="m3"/>',
            "</Points>",
            '<Data_origin X="0.000000" Y="0.000000" Z="0.000000" Relative_body="1">0</Data_origin>',
            '<Data_orientation R11="1.000000" R12="0.000000" R13="0.000000" R21="0.000000" '
            'R22="1.000000" R23="0.000000" R31="0.000000" R32="0.000000" R33="1.000000" '
            'Relative_body="1">0</Data_orientation>',
            "</Body>",
        ]
    parts += [
        "<Euler><Enabled>true</Enabled><First>Roll</First><Second>Pitch</Second>"
        "<Third>Yaw</Third></Euler>",
        "</The_6D>",
        "</QTM_Parameters_Ver_1.25>",
    ]
    return "".join(parts)


class FakeQtm:
    """The fake server; use as a context manager. ``port`` 0 picks a free one."""

    def __init__(
        self,
        bodies: list[FakeBody],
        rate: float = 100.0,
        host: str = "127.0.0.1",
        port: int = 0,
        measuring: bool = True,
        drop_rate: int = 0,
    ) -> None:
        self.bodies = bodies
        self.rate = rate
        self.host = host
        self.port = port
        self.measuring = measuring
        self.drop_rate = drop_rate
        self.t0 = time.monotonic()
        self.connections = 0
        self.frames_sent = 0
        self.commands: list[str] = []
        self._frame = 0
        self._loop = asyncio.new_event_loop()
        self._thread = threading.Thread(target=self._loop.run_forever, daemon=True, name="qtm")
        self._server: asyncio.base_events.Server | None = None
        self._clients: set[asyncio.StreamWriter] = set()
        self._tasks: set[asyncio.Task] = set()
        self._lock = threading.Lock()

    # -- control from the test thread ----------------------------------------------------

    def _call(self, coro, timeout: float = 5.0):
        return asyncio.run_coroutine_threadsafe(coro, self._loop).result(timeout)

    def start(self) -> int:
        """Start the loop and listen; returns the port."""
        self._thread.start()
        self._call(self._listen())
        return self.port

    def stop_server(self) -> None:
        """QTM goes away: stop listening and drop every client."""
        self._call(self._close())

    def restart(self) -> None:
        """QTM comes back on the same port."""
        self._call(self._listen())

    def send_event(self, code: int) -> None:
        """Send an event packet to every client (3 = capture started, 12 = QTM shutting down)."""
        self.broadcast(_packet(_EVENT, bytes([code])))

    def broadcast(self, raw: bytes) -> None:
        """Send raw bytes (e.g. a corrupted packet) to every client."""

        async def send() -> None:
            for writer in list(self._clients):
                writer.write(raw)

        self._call(send())

    def corrupted_frame(self) -> bytes:
        """A data packet whose 6D component claims more bodies than it carries."""
        good = self.frame(self.elapsed())
        payload = bytearray(good[8:])
        count_at = 16 + 8  # after <qII> and the component's <II>
        payload[count_at : count_at + 4] = (len(self.bodies) + 5).to_bytes(4, "little")
        return _packet(_DATA, bytes(payload))

    def close(self) -> None:
        if self._thread.is_alive():
            self._call(self._close())
            self._loop.call_soon_threadsafe(self._loop.stop)
            self._thread.join(5.0)
        self._loop.close()

    def __enter__(self) -> FakeQtm:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def elapsed(self) -> float:
        """[s] since the server was created (the bodies' motion time)."""
        return time.monotonic() - self.t0

    # -- the server ----------------------------------------------------------------------

    async def _listen(self) -> None:
        self._server = await asyncio.start_server(
            self._client, self.host, self.port, reuse_address=True
        )
        self.port = self._server.sockets[0].getsockname()[1]

    async def _close(self) -> None:
        if self._server is not None:
            self._server.close()
        for task in list(self._tasks):
            task.cancel()
        for writer in list(self._clients):
            writer.transport.abort()
        self._clients.clear()
        if self._server is not None:
            await self._server.wait_closed()
            self._server = None

    async def _client(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        self.connections += 1
        self._clients.add(writer)
        stream: asyncio.Task | None = None
        try:
            writer.write(_text(_COMMAND, "QTM RT Interface connected"))
            while True:
                header = await reader.readexactly(_HEADER.size)
                size, kind = _HEADER.unpack(header)
                payload = await reader.readexactly(size - _HEADER.size)
                if kind != _COMMAND:
                    writer.write(_text(_ERROR, "Command expected"))
                    continue
                command = payload.rstrip(b"\0").decode(errors="replace").strip()
                with self._lock:
                    self.commands.append(command)
                words = command.lower().split()
                if words[:2] == ["streamframes", "stop"]:
                    if stream is not None:
                        stream.cancel()
                        stream = None
                elif words[:1] == ["streamframes"]:
                    if words[2:] != ["6d"]:
                        writer.write(_text(_ERROR, f"Fake QTM only streams 6d, not {words[2:]}"))
                    elif not self.measuring:
                        writer.write(_packet(_NO_MORE_DATA, b""))
                    elif stream is None:
                        stream = asyncio.create_task(self._stream(writer))
                        self._tasks.add(stream)
                        stream.add_done_callback(self._tasks.discard)
                else:
                    writer.write(self._answer(words, command))
                await writer.drain()
        except (asyncio.IncompleteReadError, ConnectionError, asyncio.CancelledError):
            pass
        finally:
            if stream is not None:
                stream.cancel()
            self._clients.discard(writer)
            writer.transport.abort()

    def _answer(self, words: list[str], command: str) -> bytes:
        if words[:1] == ["version"] and len(words) == 2:
            return _text(_COMMAND, f"Version set to {words[1]}")
        if words == ["qtmversion"]:
            return _text(_COMMAND, "QTM Version is 2024.2 (fake, build 1)")
        if words == ["byteorder"]:
            return _text(_COMMAND, "Byte order is little endian")
        if words == ["getstate"]:
            return _packet(_EVENT, bytes([8]))  # RT from file started
        if words == ["getparameters", "6d"]:
            return _text(_XML, six_d_xml(self.bodies))
        return _text(_ERROR, f"Parse error: {command}")

    def frame(self, t: float) -> bytes:
        """One data packet with every body at motion time ``t`` [s]."""
        self._frame += 1
        bodies = list(self.bodies)  # the test may add bodies meanwhile
        body_data = b"".join(
            struct.pack("<3f9f", *position, *rotation)
            for position, rotation in (b.sample(t) for b in bodies)
        )
        component = struct.pack("<ihh", len(bodies), self.drop_rate, 0) + body_data
        component = struct.pack("<II", 8 + len(component), _COMPONENT_6D) + component
        payload = struct.pack("<qII", int(t * 1e6), self._frame, 1) + component
        return _packet(_DATA, payload)

    async def _stream(self, writer: asyncio.StreamWriter) -> None:
        period = 1.0 / self.rate
        loop = asyncio.get_running_loop()
        next_time = loop.time()
        while True:
            writer.write(self.frame(self.elapsed()))
            self.frames_sent += 1
            await writer.drain()
            next_time += period
            await asyncio.sleep(max(0.0, next_time - loop.time()))
