"""Processes that wait for their network (protocol/mesh_wait.py): the back-off, the reasons,
--connect-timeout, and sessions over real sockets in this process; the processes themselves
(an agent started 20 s before its router, Ctrl-C while waiting) in test_mesh_wait_processes.py."""

import logging
import math
import socket
import threading
import time

import pytest

from cloverleaf.kernel.tables import ScenarioError
from cloverleaf.launch import free_port
from cloverleaf.process_entry import connect_timeout, mesh_options
from cloverleaf.process_settings import MeshSettings
from cloverleaf.protocol.mesh_wait import (
    Failure,
    MeshUnreachable,
    MeshWait,
    backoff_s,
    endpoint_problem,
    listen_failure,
    probe,
    short_error,
    tcp_address,
    wait_for,
)
from cloverleaf.protocol.zenoh_transport import ZenohSettings, ZenohTransport

# what zenoh 1.x says when it cannot bind (seen with an address not on any interface)
ZENOH_LISTEN_ERROR = (
    "Can not create a new TCP listener bound to tcp/10.1.2.3:7447: [10.1.2.3:7447: Cannot assign requested address "
    "(os error 99) at /root/.cargo/git/checkouts/zenoh-9c599d5ef3e0480e/cc83980/io/zenoh-link-commons/src/tcp.rs:61.] "
    "at /root/.cargo/git/checkouts/zenoh-9c599d5ef3e0480e/cc83980/io/zenoh-links/zenoh-link-tcp/src/unicast.rs:338.")


def test_backoff_doubles_from_one_second_to_ten():
    assert [backoff_s(i) for i in range(7)] == [1, 2, 4, 8, 10, 10, 10]
    assert backoff_s(10_000) == 10  # no overflow after days of waiting


@pytest.mark.parametrize(("endpoint", "address"), [
    ("tcp/10.0.0.1:7447", ("10.0.0.1", 7447)),
    ("tls/router.local:7447?prio=1#iface=eth0", ("router.local", 7447)),
    ("tcp/[::1]:7447", ("::1", 7447)),
    ("udp/10.0.0.1:7447", None),  # not TCP-carried: nothing to probe
    ("serial//dev/ttyUSB0#baudrate=115200", None),
])
def test_tcp_address(endpoint, address):
    assert tcp_address(endpoint) == address


@pytest.mark.parametrize("endpoint", ["tcp/foo", "tcp/10.0.0.1", "tcp/:7447", "tcp/10.0.0.1:99999", "foo/1.2.3.4:5",
                                      "garbage"])
def test_a_mistyped_endpoint_is_an_error_not_a_network_to_wait_for(endpoint):
    assert endpoint_problem(endpoint)
    with pytest.raises(ScenarioError, match="endpoint"):
        mesh_options(MeshSettings(connect=(endpoint,)), "m", "client", "uav1", wait_s=math.inf)


@pytest.mark.parametrize("endpoint", ["tcp/10.0.0.1:7447", "tls/[::]:7447", "udp/0.0.0.0:7447",
                                      "serial//dev/ttyUSB0#baudrate=115200", "tcp/host:7447?prio=1"])
def test_well_formed_endpoints_pass(endpoint):
    assert endpoint_problem(endpoint) is None


def test_probe_says_why():
    port = free_port()  # nobody listens there now
    assert probe(f"tcp/127.0.0.1:{port}", 2.0) == "connection refused"
    assert probe("tcp/no-such-host.invalid:7447", 2.0).startswith("cannot resolve no-such-host.invalid")
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        assert probe(f"tcp/127.0.0.1:{s.getsockname()[1]}", 2.0) is None
    assert probe("udp/127.0.0.1:7447", 2.0) is None  # cannot tell: Zenoh tries


def test_zenoh_listen_errors_are_read_without_their_rust_locations():
    f = listen_failure(ZENOH_LISTEN_ERROR)
    assert f == Failure("cannot listen on tcp/10.1.2.3:7447", "cannot assign requested address")
    assert listen_failure("Unable to connect to any of [Single(tcp/127.0.0.1:1)]!") is None
    assert short_error("Unable to connect!  at /root/x/orchestrator.rs:447.") == "Unable to connect"


def test_connect_timeout_values():
    assert connect_timeout(None, math.inf) == math.inf and connect_timeout(None, 0.0) == 0.0
    assert connect_timeout(3.0, math.inf) == 3.0
    for bad in (-1.0, math.nan):
        with pytest.raises(ScenarioError, match="--connect-timeout"):
            connect_timeout(bad, 0.0)
    # agents and target sources wait forever unless told; the simulator tries once
    assert mesh_options(MeshSettings(), "m", "client", "uav1", wait_s=math.inf).connect_timeout_s == math.inf
    assert mesh_options(MeshSettings(connect_timeout_s=3.0), "m", "client", "uav1",
                        wait_s=math.inf).connect_timeout_s == 3.0
    assert mesh_options(MeshSettings(), "m", "router", "sim").connect_timeout_s == 0.0


def test_wait_for_says_once_per_try_and_returns_what_came(caplog):
    results = iter([Failure("no Zenoh router at tcp/x:1", "connection refused")] * 3 + ["session"])
    w = MeshWait(who="uav1", first_s=0.01, cap_s=0.04)
    with caplog.at_level(logging.INFO, logger="cloverleaf.protocol.mesh_wait"):
        assert wait_for(lambda _left: next(results), w, threading.Event()) == "session"
    lines = [r.getMessage() for r in caplog.records]
    assert lines[:3] == ["uav1: no Zenoh router at tcp/x:1 yet (connection refused); retrying in 0.01 s",
                         "uav1: no Zenoh router at tcp/x:1 yet (connection refused); retrying in 0.02 s",
                         "uav1: no Zenoh router at tcp/x:1 yet (connection refused); retrying every 0.04 s"]
    assert lines[3].startswith("uav1: the mesh is reachable after") and "(4 attempts)" in lines[3]


def test_wait_for_gives_up_after_its_timeout_or_stops_when_told():
    never = Failure("no Zenoh router at tcp/x:1", "connection refused")
    with pytest.raises(MeshUnreachable, match=r"^uav1: no Zenoh router at tcp/x:1 \(connection refused\); gave up at "
                                              r"once \(--connect-timeout 0\)$"):
        wait_for(lambda _left: never, MeshWait(who="uav1", timeout_s=0.0), threading.Event())
    stop = threading.Event()
    threading.Timer(0.2, stop.set).start()
    assert wait_for(lambda _left: never, MeshWait(who="uav1", first_s=10.0), stop) is None  # not 10 s later


def test_a_client_waits_for_its_router_and_joins_when_it_appears(caplog):
    ep = f"tcp/127.0.0.1:{free_port()}"
    routers, up = [], threading.Event()

    def router_later():
        time.sleep(1.5)
        routers.append(ZenohTransport(ZenohSettings(mode="router", listen=(ep,))))
        up.set()

    threading.Thread(target=router_later).start()
    w = MeshWait(who="uav1", first_s=0.5, cap_s=1.0, timeout_s=60.0)
    with caplog.at_level(logging.INFO, logger="cloverleaf.protocol.mesh_wait"):
        client = ZenohTransport.waiting(ZenohSettings(mode="client", connect=(ep,)), w, threading.Event())
    try:
        assert client is not None and up.wait(30)
        got = threading.Event()
        routers[0].subscribe("cloverleaf/t/**", lambda k, p: got.set())
        deadline = time.monotonic() + 20
        while not got.is_set() and time.monotonic() < deadline:
            client.publish("cloverleaf/t/status/uav1", b"here")
            got.wait(0.2)
        assert got.is_set()
    finally:
        for t in [client, *routers]:
            if t is not None:
                t.close()
    waits = [r.getMessage() for r in caplog.records if "yet" in r.getMessage()]
    assert waits and all(m.startswith(f"uav1: no Zenoh router at {ep} yet (connection refused)") for m in waits)


def test_a_peer_waits_for_its_first_peer():
    ep = f"tcp/127.0.0.1:{free_port()}"
    later, up_at = [], []

    def other_peer():
        up_at.append(time.monotonic())
        later.append(ZenohTransport(ZenohSettings(mode="peer", listen=(ep,))))

    timer = threading.Timer(1.5, other_peer)
    timer.start()
    w = MeshWait(who="uav1", first_s=0.5, cap_s=1.0, timeout_s=60.0)
    peer = ZenohTransport.waiting(ZenohSettings(mode="peer", connect=(ep,)), w, threading.Event())
    returned_at = time.monotonic()
    timer.join()
    try:
        assert peer is not None and later
        assert returned_at > up_at[0]  # it came back once the other peer was there, not before
    finally:
        for t in [peer, *later]:
            if t is not None:
                t.close()


def test_a_peer_waits_for_a_first_peer_and_a_timeout_is_one_clean_error():
    ep = f"tcp/127.0.0.1:{free_port()}"
    with pytest.raises(MeshUnreachable, match=r"no Zenoh peer or router at .* \(connection refused\); gave up after"):
        ZenohTransport.waiting(ZenohSettings(mode="peer", connect=(ep,)),
                               MeshWait(who="uav2", first_s=0.2, timeout_s=1.0), threading.Event())
    with pytest.raises(MeshUnreachable, match=r"cannot listen on tcp/127.0.0.1:\d+ \(address already in use\)"), \
            socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        busy = f"tcp/127.0.0.1:{taken.getsockname()[1]}"
        ZenohTransport.waiting(ZenohSettings(mode="router", listen=(busy,)), MeshWait(who="sim", timeout_s=0.0),
                               threading.Event())


def test_the_shipped_systemd_unit_starts_the_shipped_agent_settings():
    """docs/examples/cloverleaf-agent.service (docs/deploy.md §3) and the uav1.json it runs."""
    import configparser
    import shlex
    from pathlib import Path

    from cloverleaf.cli import build_parser
    from cloverleaf.kernel.settings import load
    from cloverleaf.process_settings import AgentSettings

    examples = Path(__file__).resolve().parents[1] / "docs" / "examples"
    unit = configparser.ConfigParser(interpolation=None, strict=False)  # systemd repeats keys (Environment=)
    unit.optionxform = str  # systemd keys are case-sensitive
    unit.read_string((examples / "cloverleaf-agent.service").read_text())
    assert unit["Unit"]["After"] == unit["Unit"]["Wants"] == "network-online.target"
    service = unit["Service"]
    assert service["Restart"] == "on-failure" and float(service["RestartSec"]) > 0
    assert service["User"] == "cloverleaf" and service["KillSignal"] in ("SIGTERM", "SIGINT")
    argv = shlex.split(service["ExecStart"])
    assert argv[:2] == ["/opt/cloverleaf/.venv/bin/cloverleaf", "agent"]
    args = build_parser().parse_args(argv[1:])
    assert args.config == "/etc/cloverleaf/uav1.json"
    settings = load(AgentSettings, examples / "uav1.json")  # what would be in /etc/cloverleaf
    assert settings.vehicle_id == "uav1" and settings.mesh.connect and settings.mesh.connect_timeout_s is None


def test_a_launch_gives_its_children_a_minute_not_forever(scenario_dir):
    """`cloverleaf launch` starts agents and the target source once the simulator listens:
    one that cannot reach it has a broken mesh and exits (status 5), named by the launcher."""
    import shutil

    from cloverleaf.mission_plan import CHILD_CONNECT_TIMEOUT_S, LaunchConfig, plan_mission
    from cloverleaf.process_entry import scenario_of

    cfg = LaunchConfig(scenario=str(scenario_dir / "case4.toml"), field=True)
    plan = plan_mission(cfg, scenario_of(cfg.scenario, None), "case4-1")
    try:
        children = [*plan.agents, plan.target]
        assert all(c.settings.mesh.connect_timeout_s == CHILD_CONNECT_TIMEOUT_S == 60.0 for c in children)
        assert plan.sim.settings.mesh.connect_timeout_s is None  # the simulator listens: one try
    finally:
        shutil.rmtree(plan.workdir, ignore_errors=True)
