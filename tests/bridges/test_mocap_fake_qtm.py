"""The fake QTM server against the UNMODIFIED qtm-rt client: if these pass, the bridge's
tests talk to something that looks like QTM on the wire."""

from __future__ import annotations

import asyncio
import math

import pytest
import qtm_rt

from mocap_bridge.qtm_frames import parse_six_d_parameters, yaw_from_rotation
from tests.bridges.fake_qtm import FakeBody, FakeQtm


def _bodies() -> list[FakeBody]:
    return [
        FakeBody("rosie0", lambda t: (1500.0, -700.0, 120.0, 0.5)),
        FakeBody("ghost", lambda t: None),
    ]


async def _session(port: int) -> tuple[list, bytes, bytes]:
    conn = await qtm_rt.connect("127.0.0.1", port, version="1.25", timeout=2)
    assert conn is not None
    try:
        version = await conn.qtm_version()
        xml = await conn.get_parameters(parameters=["6d"])
        packets: list = []
        got = asyncio.Event()

        def on_packet(packet) -> None:
            packets.append(packet)
            if len(packets) >= 5:
                got.set()

        await conn.stream_frames(frames="frequency:100", components=["6d"], on_packet=on_packet)
        await asyncio.wait_for(got.wait(), 5)
        await conn.stream_frames_stop()
        return packets, xml, version
    finally:
        conn.disconnect()


def test_qtm_rt_client_reads_parameters_and_6d_frames():
    with FakeQtm(_bodies()) as qtm:
        packets, xml, version = asyncio.run(_session(qtm.port))
        assert qtm.commands[:3] == ["version 1.25", "qtmversion", "getparameters 6d"]
        assert qtm.commands[3] == "streamframes frequency:100 6d"
    assert version.startswith(b"QTM Version is")
    assert parse_six_d_parameters(xml).names == ("rosie0", "ghost")
    frames = [p.framenumber for p in packets]
    assert frames == sorted(frames) and len(set(frames)) == len(frames)
    info, bodies = packets[-1].get_6d()
    assert info.body_count == 2
    (position, rotation), (lost_position, lost_rotation) = bodies
    assert (position.x, position.y, position.z) == pytest.approx((1500.0, -700.0, 120.0))
    assert yaw_from_rotation(rotation.matrix) == pytest.approx(0.5, abs=1e-6)
    assert math.isnan(lost_position.x) and all(math.isnan(v) for v in lost_rotation.matrix)


def test_qtm_rt_client_survives_a_restart_of_the_fake():
    with FakeQtm(_bodies()) as qtm:
        asyncio.run(_session(qtm.port))
        qtm.stop_server()
        assert asyncio.run(qtm_rt.connect("127.0.0.1", qtm.port, timeout=1)) is None
        qtm.restart()
        packets, _, _ = asyncio.run(_session(qtm.port))
        assert len(packets) >= 5
        assert qtm.connections == 2
