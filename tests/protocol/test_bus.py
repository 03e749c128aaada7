"""The bus over a real router process: plain and secured (mTLS + access control)."""

from __future__ import annotations

import subprocess
import threading
import time
from collections import Counter
from pathlib import Path

import pytest
import zenoh

from protocol import keys
from protocol.bus import (
    BusError,
    SampleQueue,
    config_path,
    declare_publisher,
    declare_token,
    load_config,
    open_session,
    publish,
    subscribe,
    watch_liveliness,
)
from protocol.messages import EStop, Event, Pose, Twist, encode
from tests.harness import ProcessGroup, free_port, ltl_fleet_command, wait_until

pytestmark = pytest.mark.process

NS = "fleet"


def _twist(robot: str, seq: int = 0) -> Twist:
    return Twist(t=float(seq), seq=seq, robot=robot, vx=0.1, vy=0.0, w=0.0, source="auto")


class Received:
    """Thread-safe list of (key, message) with a polling helper."""

    def __init__(self) -> None:
        self.items: list[tuple[str, object]] = []
        self.rejected: list[tuple[str, str]] = []
        self._lock = threading.Lock()

    def on_message(self, key: str, msg: object) -> None:
        with self._lock:
            self.items.append((key, msg))

    def on_reject(self, key: str, err: Exception) -> None:
        with self._lock:
            self.rejected.append((key, str(err)))

    def key_list(self) -> list[str]:
        with self._lock:
            return [k for k, _ in self.items]


def _client(
    endpoint: str, config: str | Path = "broker_config/client.json5", identity: str | None = None
):
    return open_session(load_config(config, connect=[endpoint], identity=identity))


def test_router_carries_messages_between_two_clients(router: str) -> None:
    with _client(router) as a, _client(router) as b:
        got = Received()
        sub = subscribe(b, keys.robot_all(NS), got.on_message, on_reject=got.on_reject)
        pub = declare_publisher(a, keys.cmd_vel(NS, "rosie0"))
        # Discovery takes a moment: publish until the first sample arrives (bounded).
        assert wait_until(lambda: (publish(pub, _twist("rosie0")), got.items)[1], 10.0)
        assert all(k == "fleet/robot/rosie0/cmd_vel" for k in got.key_list())
        # Events are reliable and blocking: none lost, in order (cmd_vel may drop by design).
        events = declare_publisher(a, keys.event(NS, "rosie0"))
        for seq in range(1, 51):
            publish(events, Event(t=float(seq), source="rosie0", kind="info", data={"seq": seq}))
        assert wait_until(lambda: got.items[-1][1].t == 50.0, 5.0)
        seqs = [m.data["seq"] for k, m in got.items if k.endswith("/event")]
        assert seqs == list(range(1, 51))
        # A malformed payload is rejected and counted, never delivered or raised.
        a.put(keys.cmd_vel(NS, "rosie0"), b"\xc1garbage")
        assert wait_until(lambda: got.rejected, 5.0)
        assert got.rejected[0][0] == "fleet/robot/rosie0/cmd_vel"
        sub.undeclare()


def test_wrong_type_and_foreign_id_are_rejected_by_the_subscriber(router: str) -> None:
    got = Received()
    with _client(router) as a, _client(router) as b:
        sub = subscribe(b, keys.mocap_all(NS), got.on_message, Pose, got.on_reject)
        key = keys.mocap(NS, "rosie0")
        pub = declare_publisher(a, key)
        pose = Pose(t=1.0, body="rosie0", x=1.0, y=0.0, yaw=0.0)
        assert wait_until(lambda: (publish(pub, pose), got.items)[1], 10.0)
        a.put(key, encode(_twist("rosie0")))  # a twist on a pose key
        assert wait_until(lambda: got.rejected, 5.0)
        assert got.rejected[0][0] == key and "expected 'pose'" in got.rejected[0][1]
        sub.undeclare()


def test_a_blocked_handler_stalls_neither_the_link_nor_the_other_subscriptions(
    router: str,
) -> None:
    """Handlers run on their subscription's own thread (`SampleQueue`), never on Zenoh's
    receive thread: while one handler is stuck, the session still receives, other
    subscriptions of the same session are served, and what the stuck one missed is queued,
    in order, not lost. (zenoh-python's own callbacks queue about 256 samples: then the
    stuck handler holds the link's receive thread, and nothing else arrives.)"""
    release = threading.Event()
    slow: list[int] = []
    fast = Received()

    def stuck(key: str, msg: Event) -> None:
        release.wait(30)
        slow.append(msg.data["seq"])

    with _client(router) as a, _client(router) as b:
        subs = [
            subscribe(b, keys.event(NS, "rosie0"), stuck, Event),
            subscribe(b, keys.event(NS, "rosie1"), fast.on_message, Event),
        ]
        events = {r: declare_publisher(a, keys.event(NS, r)) for r in ("rosie0", "rosie1")}

        def event(seq: int) -> Event:
            return Event(t=float(seq), source="x", kind="info", data={"seq": seq})

        assert wait_until(lambda: (publish(events["rosie1"], event(0)), fast.items)[1], 10.0)
        n = 2000
        for seq in range(1, n + 1):
            publish(events["rosie0"], event(seq))  # the first one blocks its handler
        for seq in range(1, n + 1):
            publish(events["rosie1"], event(seq))
        # The other subscription gets all of its samples while the first handler is stuck.
        assert wait_until(lambda: fast.items[-1][1].data["seq"] == n, 20.0), len(fast.items)
        assert slow == []
        release.set()
        assert wait_until(lambda: len(slow) == n, 20.0), len(slow)
        assert slow == list(range(1, n + 1))
        for sub in subs:
            sub.undeclare()


def test_undeclare_drains_on_request_and_drops_otherwise(router: str) -> None:
    """A recorder's ``undeclare(drain=True)`` still hands over every sample received
    until then; a node's plain ``undeclare()`` drops the queue."""
    gate = threading.Event()
    seen: dict[str, list[int]] = {"drain": [], "drop": []}
    arrived: Counter[str] = Counter()

    def handler(name: str):
        def handle(sample: zenoh.Sample) -> None:
            gate.wait(30)
            seen[name].append(int(sample.payload.to_bytes()))

        return handle

    def probe(sample: zenoh.Sample) -> None:
        arrived[str(sample.key_expr)] += 1

    with _client(router) as a, _client(router) as b:
        queues = {n: SampleQueue(b, f"fleet/test/{n}", handler(n)) for n in seen}
        watch = SampleQueue(b, "fleet/test/*", probe)
        block = zenoh.CongestionControl.BLOCK
        pubs = {n: a.declare_publisher(f"fleet/test/{n}", congestion_control=block) for n in seen}
        assert wait_until(lambda: (pubs["drop"].put(b"0"), arrived["fleet/test/drop"])[1], 10)
        primed = arrived["fleet/test/drop"]
        for pub in pubs.values():
            for i in range(1, 101):
                pub.put(str(i).encode())
        # Everything sent has reached the session (the probe saw it) while both are stuck.
        assert wait_until(lambda: arrived["fleet/test/drain"] == 100, 10.0), arrived
        assert wait_until(lambda: arrived["fleet/test/drop"] >= primed + 100, 10.0), arrived
        watch.undeclare()
        threading.Timer(0.2, gate.set).start()
        queues["drop"].undeclare()
        queues["drain"].undeclare(drain=True, timeout=None)
        assert seen["drain"] == list(range(1, 101))
        assert len(seen["drop"]) <= 1  # at most the one it was stuck in


def test_a_drain_waits_while_the_backlog_moves_and_not_once_it_stands(router: str) -> None:
    """``undeclare(drain=True, idle=...)``: a backlog written slowly but steadily is written
    to the end, however long that takes; a handler that stops handing samples over (stuck)
    is waited for ``idle`` seconds only, so the recorder can still finish its file."""
    seen: dict[str, list[int]] = {"slow": [], "stuck": []}
    arrived: Counter[str] = Counter()
    stuck = threading.Event()

    def slow(sample: zenoh.Sample) -> None:
        time.sleep(0.02)  # 50 samples a second: 100 take 2 s, four times the idle bound
        seen["slow"].append(int(sample.payload.to_bytes()))

    def stuck_handler(sample: zenoh.Sample) -> None:
        seen["stuck"].append(int(sample.payload.to_bytes()))
        stuck.wait(30)

    def probe(sample: zenoh.Sample) -> None:
        arrived[str(sample.key_expr)] += 1

    with _client(router) as a, _client(router) as b:
        queues = {
            "slow": SampleQueue(b, "fleet/test/slow", slow),
            "stuck": SampleQueue(b, "fleet/test/stuck", stuck_handler),
        }
        watch = SampleQueue(b, "fleet/test/*", probe)
        block = zenoh.CongestionControl.BLOCK
        pubs = {n: a.declare_publisher(f"fleet/test/{n}", congestion_control=block) for n in seen}
        assert wait_until(lambda: (pubs["slow"].put(b"0"), arrived["fleet/test/slow"])[1], 10)
        primed = arrived["fleet/test/slow"]
        for pub in pubs.values():
            for i in range(1, 101):
                pub.put(str(i).encode())
        assert wait_until(lambda: arrived["fleet/test/stuck"] == 100, 10.0), arrived
        assert wait_until(lambda: arrived["fleet/test/slow"] >= primed + 100, 10.0), arrived
        watch.undeclare()
        queues["slow"].undeclare(drain=True, timeout=None, idle=0.5)
        assert seen["slow"][-100:] == list(range(1, 101))
        t0 = time.monotonic()
        queues["stuck"].undeclare(drain=True, timeout=None, idle=0.5)
        waited = time.monotonic() - t0
        stuck.set()
        assert seen["stuck"] == [1] and 0.5 <= waited < 5.0, (seen["stuck"], waited)


def test_liveliness_token_vanishes_when_process_dies(router: str, procs: ProcessGroup) -> None:
    seen: dict[str, bool] = {}
    with _client(router) as watcher:
        sub = watch_liveliness(
            watcher, NS, lambda role, ident, alive: seen.__setitem__(ident, alive)
        )
        with _client(router) as agent:
            token = declare_token(agent, NS, "agent", "rosie0")
            assert wait_until(lambda: seen.get("rosie0") is True, 5.0)
            token.undeclare()
            assert wait_until(lambda: seen.get("rosie0") is False, 5.0)
        # A process killed with SIGKILL: the router's lease (1 s) notices it.
        script = (
            "import time, zenoh\n"
            "from protocol.bus import load_config, open_session, declare_token\n"
            f"s = open_session(load_config(connect=['{router}']))\n"
            "t = declare_token(s, 'fleet', 'agent', 'rosie1')\n"
            "print('token', flush=True)\n"
            "time.sleep(60)\n"
        )
        import sys

        procs.start("holder", [sys.executable, "-c", script])
        assert procs.wait_for_output("holder", "token", 20.0), procs.describe()
        assert wait_until(lambda: seen.get("rosie1") is True, 5.0)
        t0 = time.monotonic()
        procs.stop("holder", sig=9)
        assert wait_until(lambda: seen.get("rosie1") is False, 5.0)
        assert time.monotonic() - t0 < 3.0
        sub.undeclare()


def test_unreachable_router_is_one_clear_error() -> None:
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    config = load_config(connect=[endpoint])
    config.insert_json5("connect/timeout_ms", "500")
    with pytest.raises(BusError) as err:
        open_session(config)
    assert endpoint in str(err.value) and "ltl-fleet router" in str(err.value)


def test_missing_config_file_is_named() -> None:
    with pytest.raises(BusError) as err:
        load_config("no/such/config.json5")
    assert str(err.value) == "no/such/config.json5: no such Zenoh config file"


def test_invalid_config_names_the_file(tmp_path: Path) -> None:
    bad = tmp_path / "bad.json5"
    bad.write_text('{mode: "routr"}')
    with pytest.raises(BusError) as err:
        load_config(bad)
    assert str(err.value).startswith(f"{bad}: invalid Zenoh config: unknown variant `routr`")


def test_router_port_in_use_is_one_line(procs: ProcessGroup, router: str) -> None:
    result = subprocess.run(
        [*ltl_fleet_command(), "router", "--listen", router],
        capture_output=True,
        text=True,
        timeout=30,
    )
    assert result.returncode == 1
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith(f"ltl-fleet router: error: cannot listen on {router}")
    assert "Address already in use" in lines[0]


# -- secured bus ---------------------------------------------------------------------------


@pytest.fixture(scope="module")
def cert_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("certs")
    script = config_path("broker_config/secure/make_certs.sh")
    subprocess.run(
        ["bash", str(script), str(out), "router", "operator", "sim", "rosie0", "rosie1"],
        check=True,
        capture_output=True,
        timeout=60,
    )
    return out


@pytest.fixture
def secure_router(procs: ProcessGroup, cert_dir: Path) -> str:
    endpoint = f"tls/127.0.0.1:{free_port()}"
    procs.start(
        "secure-router",
        [
            *ltl_fleet_command(),
            "router",
            "--config",
            "broker_config/secure/router.json5",
            "--listen",
            endpoint,
        ],
        env={"LTL_FLEET_CERT_DIR": str(cert_dir)},
    )
    assert procs.wait_for_output("secure-router", "router listening on", 20.0), procs.describe()
    return endpoint


SECURE_CLIENT = "broker_config/secure/client.json5"


def _secure_client(endpoint: str, cert_dir: Path, identity: str, monkeypatch) -> zenoh.Session:
    monkeypatch.setenv("LTL_FLEET_CERT_DIR", str(cert_dir))
    monkeypatch.delenv("LTL_FLEET_IDENTITY", raising=False)
    return _client(endpoint, SECURE_CLIENT, identity=identity)


def test_client_without_certificate_is_refused(
    secure_router: str, cert_dir: Path, tmp_path: Path
) -> None:
    conf = tmp_path / "nocert.json5"
    conf.write_text(
        f'{{mode: "client", connect: {{endpoints: ["{secure_router}"], timeout_ms: 2000}},'
        " scouting: {multicast: {enabled: false}},"
        f' transport: {{link: {{tls: {{root_ca_certificate: "{cert_dir}/ca.pem"}}}}}}}}'
    )
    with pytest.raises(BusError) as err:
        open_session(load_config(conf))
    assert "cannot reach the Zenoh router" in str(err.value)


@pytest.mark.parametrize(("me", "victim"), [("rosie1", "rosie0"), ("rosie0", "rosie1")])
def test_robot_certificate_publishes_only_its_own_keys(
    secure_router: str, cert_dir: Path, monkeypatch, me: str, victim: str
) -> None:
    got = Received()
    with (
        _secure_client(secure_router, cert_dir, "operator", monkeypatch) as operator,
        _secure_client(secure_router, cert_dir, me, monkeypatch) as robot,
    ):
        sub = subscribe(operator, keys.everything(NS), got.on_message, on_reject=got.on_reject)
        own = declare_publisher(robot, keys.cmd_vel(NS, me))
        other = declare_publisher(robot, keys.cmd_vel(NS, victim))
        estop = declare_publisher(robot, keys.estop(NS))
        # Its own cmd_vel gets through (publish until discovery completes) ...
        assert wait_until(lambda: (publish(own, _twist(me)), got.items)[1], 10.0)
        # ... the other robot's cmd_vel and the e-stop release never do.
        for seq in range(20):
            publish(other, _twist(victim, seq))
            publish(estop, EStop(t=float(seq), engaged=False, source=me, reason="release"))
            publish(own, _twist(me, 100 + seq))
        assert wait_until(lambda: any(getattr(m, "seq", 0) == 119 for _, m in got.items), 5.0)
        time.sleep(0.2)
        assert set(got.key_list()) == {f"fleet/robot/{me}/cmd_vel"}
        sub.undeclare()


def test_robot_certificate_cannot_subscribe_to_other_robots_commands(
    secure_router: str, cert_dir: Path, monkeypatch
) -> None:
    """rosie0's certificate subscribes to rosie1's commands and receives none, while the
    simulator's certificate (allowed to) receives them through the same live router: the
    positive control that the commands were flowing all along."""
    spied, own, control = Received(), Received(), Received()
    with (
        _secure_client(secure_router, cert_dir, "rosie0", monkeypatch) as rosie0,
        _secure_client(secure_router, cert_dir, "rosie1", monkeypatch) as rosie1,
        _secure_client(secure_router, cert_dir, "sim", monkeypatch) as sim,
    ):
        spy = subscribe(rosie0, keys.cmd_vel(NS, "rosie1"), spied.on_message)
        own_sub = subscribe(rosie0, keys.cmd_vel(NS, "rosie0"), own.on_message)
        allowed = subscribe(sim, keys.cmd_vel_all(NS), control.on_message)
        pub1 = declare_publisher(rosie1, keys.cmd_vel(NS, "rosie1"))
        pub0 = declare_publisher(rosie1, keys.cmd_vel(NS, "rosie0"))  # denied at ingress too
        sent = 0

        def publish_both() -> bool:
            nonlocal sent
            sent += 1
            publish(pub1, _twist("rosie1", sent))
            publish(pub0, _twist("rosie0", sent))
            return any(m.seq >= 30 for _, m in control.items)

        # The simulator receives rosie1's commands (publishing until discovery completes
        # and 30 more were sent; cmd_vel may drop by design, so not necessarily all) ...
        assert wait_until(lambda: (publish_both(), control.items)[1], 10.0)
        assert wait_until(publish_both, 10.0)
        time.sleep(0.3)  # what the router would forward to rosie0 has had time to arrive
        # ... never the one rosie1 forged for rosie0, and rosie0 receives nothing at all.
        assert set(control.key_list()) == {keys.cmd_vel(NS, "rosie1")}
        assert spied.items == [] and own.items == []
        spy.undeclare()
        own_sub.undeclare()
        allowed.undeclare()
