"""Zenoh mutual TLS with access control by certificate common name (real sessions on
loopback)."""

import time

import pytest

from cloverleaf.certs import make_mission_certs
from cloverleaf.launch import free_port
from cloverleaf.protocol.zenoh_transport import ZenohSettings, ZenohTransport, mission_acl


@pytest.fixture(scope="module")
def pki(tmp_path_factory):
    root = tmp_path_factory.mktemp("pki")
    good = make_mission_certs(root / "mission", ["sim", "uav1", "uav2", "viewer"])
    other = make_mission_certs(root / "other", ["uav1"])  # same names, another CA
    return good, other


@pytest.fixture
def router(pki):
    good, _ = pki
    ep = f"tls/127.0.0.1:{free_port()}"
    r = ZenohTransport(ZenohSettings(mode="router", listen=(ep,), tls_dir=str(good), tls_name="sim",
                                     acl=mission_acl(["uav1", "uav2", "viewer"])))
    yield ep
    r.close()


def client(ep, tls_dir, name):
    return ZenohTransport(ZenohSettings(mode="client", connect=(ep,), tls_dir=str(tls_dir), tls_name=name))


def test_agent_cannot_publish_on_another_agents_plan_key(pki, router):
    good, _ = pki
    u1, u2 = client(router, good, "uav1"), client(router, good, "uav2")
    try:
        got = []
        u2.subscribe("cloverleaf/m/**", lambda k, p: got.append((k, p)))  # everything, the tick key too
        time.sleep(0.5)
        u1.publish("cloverleaf/m/plan/uav1", b"own")
        u1.publish("cloverleaf/m/plan/uav2", b"forged")
        u1.publish("cloverleaf/m/tick", b"forged tick")  # it cannot end the mission
        u1.publish("cloverleaf/m/status/uav2", b"forged release")  # nor release another agent
        u1.publish("cloverleaf/m/state/uav2", b"forged state")
        deadline = time.monotonic() + 3
        while not got and time.monotonic() < deadline:
            time.sleep(0.05)
        time.sleep(0.3)
        assert got == [("cloverleaf/m/plan/uav1", b"own")]
    finally:
        u1.close()
        u2.close()


def test_an_agent_cannot_answer_a_query_for_another_agents_plan(pki, router):
    """A late joiner asks for every peer's latest plan: a forger (uav1) serving uav2's key
    is refused by the router, and uav2's own answer comes through."""
    good, _ = pki
    u1, u2, sim = client(router, good, "uav1"), client(router, good, "uav2"), client(router, good, "sim")
    try:
        u1.serve("cloverleaf/m/plan/uav1", lambda: b"own")
        u1.serve("cloverleaf/m/plan/uav2", lambda: b"forged")
        time.sleep(0.5)
        # (one reply per key survives a query's consolidation, so ask before uav2 answers too)
        assert sorted(sim.query("cloverleaf/m/plan/*", 2.0)) == [("cloverleaf/m/plan/uav1", b"own")]
        u2.serve("cloverleaf/m/plan/uav2", lambda: b"genuine")
        time.sleep(0.5)
        got = sorted(sim.query("cloverleaf/m/plan/*", 2.0))
        assert got == [("cloverleaf/m/plan/uav1", b"own"), ("cloverleaf/m/plan/uav2", b"genuine")]
    finally:
        for t in (u1, u2, sim):
            t.close()


def test_certificate_from_another_ca_is_refused(pki, router):
    _, other = pki
    with pytest.raises(Exception, match=r"(?i)unable to connect"):
        client(router, other, "uav1")


def test_plaintext_process_cannot_join_a_tls_mission(router):
    plain_ep = router.replace("tls/", "tcp/")
    with pytest.raises(Exception, match=r"(?i)unable to connect"):
        ZenohTransport(ZenohSettings(mode="client", connect=(plain_ep,)))


@pytest.mark.slow
def test_launch_over_tls(scenario_dir, tmp_path):
    import json
    import subprocess
    import sys

    js = tmp_path / "o.json"
    out = subprocess.run([sys.executable, "-m", "cloverleaf.cli", "launch", str(scenario_dir / "case4.toml"), "--quiet",
                          "--tls", str(tmp_path / "certs"), "--json", str(js)], capture_output=True, text=True,
                         timeout=240)
    assert out.returncode == 0, out.stderr[-2000:]
    data = json.loads(js.read_text())
    assert data["coverage"] >= 0.95 and data["mesh"]["missing_plans"] == 0
    assert (tmp_path / "certs" / "uav2.pem").exists()


def test_target_sources_and_detectors_may_put_only_on_their_own_target():
    from cloverleaf.protocol.zenoh_transport import mission_acl

    acl = mission_acl(["uav1", "source-tgt1", "detector-tgt1"])
    puts = {r["id"]: r["key_exprs"] for r in acl["rules"] if r["messages"] == ["put"]}
    assert puts["source-tgt1-writes"] == ["cloverleaf/*/target/tgt1"]
    assert puts["detector-tgt1-writes"] == ["cloverleaf/*/detection/tgt1"]
    pol = {p["id"]: p["rules"] for p in acl["policies"]}
    assert pol["source-tgt1"] == ["read", "deliver", "source-tgt1-writes"]  # no plan, status or answers
    assert puts["uav1-writes"] == ["cloverleaf/*/plan/uav1", "cloverleaf/*/status/uav1"]


def test_only_an_agent_holds_its_own_liveliness(pki, router):
    """Neither the read-only viewer nor another agent can keep uav2 in the team."""
    good, _ = pki
    sim, viewer, u1 = client(router, good, "sim"), client(router, good, "viewer"), client(router, good, "uav1")
    try:
        seen = []
        sim.watch_liveliness("cloverleaf/m/alive/*", lambda k, alive: seen.append((k, alive)))
        time.sleep(0.5)
        viewer.declare_token("cloverleaf/m/alive/uav2")
        u1.declare_token("cloverleaf/m/alive/uav2")
        u1.declare_token("cloverleaf/m/alive/uav1")
        deadline = time.monotonic() + 3
        while not seen and time.monotonic() < deadline:
            time.sleep(0.05)
        time.sleep(0.5)
        assert seen == [("cloverleaf/m/alive/uav1", True)]
    finally:
        for c in (sim, viewer, u1):
            c.close()


def test_only_the_simulator_holds_alive_sim(pki, router):
    """The agents' sign that their state source is there: no agent can fake it."""
    good, _ = pki
    sim, u1, u2 = client(router, good, "sim"), client(router, good, "uav1"), client(router, good, "uav2")
    try:
        seen = []
        u2.watch_liveliness("cloverleaf/m/alive/*", lambda k, alive: seen.append((k, alive)))
        time.sleep(0.5)
        u1.declare_token("cloverleaf/m/alive/sim")
        time.sleep(1.0)
        assert seen == []
        sim.declare_token("cloverleaf/m/alive/sim")
        deadline = time.monotonic() + 3
        while not seen and time.monotonic() < deadline:
            time.sleep(0.05)
        assert seen == [("cloverleaf/m/alive/sim", True)]
    finally:
        for c in (sim, u1, u2):
            c.close()
