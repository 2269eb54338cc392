"""Confirmed commands: the bridge tracks every command that has a COMMAND_ACK; with every
bridge → autopilot packet dropped (a UDP proxy in the middle) it reports itself not engaged
within 3 s of the first unanswered command, and engaged again within 3 s of the drops
ending; refusals and timeouts are counted and logged by name."""

import logging
import math
import time
from types import SimpleNamespace

import numpy as np
from _udp_proxy import UdpProxy
from _vehicle import START_UNIX, wait

from cloverleaf.agents.config import BridgeConfig
from cloverleaf.agents.mavlink_bridge import MavlinkBridge
from cloverleaf.agents.mavlink_commands import CommandTracker, ConfirmedCommands
from cloverleaf.kernel.plan import Plan
from cloverleaf.protocol.mavlink.connection import ONBOARD_COMPONENT, M


def turning_plan(bank_deg: float = 15.0) -> Plan:
    t = np.linspace(0, 400, 11)
    return Plan(t, np.tile([0, 0, 15.0, 0], (11, 1)).astype(float), np.tile([0.0, math.radians(bank_deg)], (11, 1)),
                (0.0, 0.0), 91.44)



def bridge_via(port, scenario, **kw):
    return MavlinkBridge(BridgeConfig(connection=f"udpout:127.0.0.1:{port}", vehicle_id="uav1",
                                      home_lat_deg=scenario.home_lat_deg, home_lon_deg=scenario.home_lon_deg,
                                      alt_m=91.44, mission_start_unix_s=START_UNIX, engage=True, **kw))


def test_a_deaf_autopilot_releases_the_agent_and_acks_coming_back_engage_it(vehicle, caplog):
    proxy = UdpProxy(vehicle.ep.port)
    bridge = bridge_via(proxy.port, vehicle.scenario)
    try:
        bridge.start()
        bridge.fly(turning_plan(), (0.0, 0.0))
        assert wait(lambda: bridge.health().engaged)
        assert wait(lambda: bridge.commands.counts.acked >= 7)  # the streams, GUIDED, speed, the guided point
        sent_before = bridge.commands.counts.sent
        time.sleep(2.5)  # the speed holds, yet a confirmed command goes every second
        assert bridge.commands.counts.sent >= sent_before + 2
        assert bridge.commands.counts.unanswered == 0 and not bridge.health().released

        with caplog.at_level(logging.WARNING):
            proxy.drop_up.set()  # every bridge → autopilot packet from now on; telemetry still flows
            assert wait(lambda: bridge.health().released)
            h = bridge.health()
            tr = bridge.commands.tracker
            assert not h.engaged and "autopilot not acknowledging commands" in h.note and "DO_CHANGE_SPEED" in h.note
            # measured on the bridge's own clock: from the first unanswered command's send to going deaf
            assert bridge.commands.deaf_at - bridge.commands.deaf_since <= 3.0, tr.counts
            assert bridge.state() is not None and bridge.state().t_s > 0  # telemetry never stopped
            time.sleep(1.0)
            proxy.drop_up.clear()
            back = time.monotonic()
            assert wait(lambda: not bridge.health().released)
            assert bridge.commands.engaged_at - back <= 3.0
            print(f"deaf after {bridge.commands.deaf_at - bridge.commands.deaf_since:.2f} s, engaged again after "
                  f"{bridge.commands.engaged_at - back:.2f} s")
        counts = dict(bridge.health().commands)
        assert counts["unanswered"] >= 2 and counts["refused"] == 0 and counts["acked"] > 7
        assert counts["sent"] >= counts["acked"] + counts["unanswered"]
        said = [r.getMessage() for r in caplog.records]
        assert any("DO_CHANGE_SPEED unanswered" in s for s in said)
        assert any("not acknowledging" in s for s in said) and any("acknowledges commands again" in s for s in said)
        # the roll stream stopped while deaf; the agent replans before it resumes
        assert bridge._plan is None
        n = vehicle.ep.counters.attitude_targets
        bridge.fly(turning_plan(), (0.0, 0.0))
        assert wait(lambda: vehicle.ep.counters.attitude_targets > n + 3)
    finally:
        bridge.close()
        proxy.close()


def test_refusals_are_counted_and_logged_by_name_not_every_time(caplog):
    tr = CommandTracker("uav1", ack_timeout_s=1.0, deaf_after_s=2.0)
    with caplog.at_level(logging.WARNING):
        for k in range(5):
            tr.sent(M.MAV_CMD_DO_CHANGE_SPEED, "DO_CHANGE_SPEED", float(k))
            assert tr.acked(M.MAV_CMD_DO_CHANGE_SPEED, "DENIED", False, k + 0.1)
    assert tr.counts.refused == 5 and tr.counts.acked == 0 and tr.last_refused == "DO_CHANGE_SPEED DENIED"
    lines = [r.getMessage() for r in caplog.records]
    assert lines == ["uav1: the autopilot refused DO_CHANGE_SPEED: DENIED"]  # once per 10 s
    assert not tr.acked(M.MAV_CMD_DO_REPOSITION, "ACCEPTED", True, 6.0)  # nothing pending of that id: not ours
    tr.sent(M.MAV_CMD_DO_REPOSITION, "DO_REPOSITION", 10.0)
    tr.expire(10.9)
    assert tr.counts.unanswered == 0
    tr.expire(11.1)
    assert tr.counts.unanswered == 1 and not tr.deaf(11.1)  # one lost ACK is not a deaf autopilot
    tr.sent(M.MAV_CMD_DO_CHANGE_SPEED, "DO_CHANGE_SPEED", 11.0)
    tr.expire(12.1)
    assert tr.deaf(12.1) and "2 unanswered, last DO_CHANGE_SPEED" in tr.note()
    tr.sent(M.MAV_CMD_DO_CHANGE_SPEED, "DO_CHANGE_SPEED", 12.5)
    tr.acked(M.MAV_CMD_DO_CHANGE_SPEED, "ACCEPTED", True, 12.6)
    assert not tr.deaf(12.6)


def test_an_ack_addressed_to_another_client_is_not_ours():
    sent = []
    mav = SimpleNamespace(peer=(1, 1), command_long=lambda *a: sent.append(a), send=lambda *a: sent.append(a))
    cc = ConfirmedCommands(mav, "uav1", 1.5, 2.0)
    cc.command_long(M.MAV_CMD_DO_CHANGE_SPEED, 0, 20.0, -1)

    def ack(result, target):
        return SimpleNamespace(command=M.MAV_CMD_DO_CHANGE_SPEED, result=result, target_system=target[0],
                               target_component=target[1])

    cc.on_ack(ack(M.MAV_RESULT_DENIED, (255, 190)), 1)  # a ground station's
    assert cc.counts.refused == 0 and cc.counts.acked == 0
    cc.on_ack(ack(M.MAV_RESULT_ACCEPTED, (1, ONBOARD_COMPONENT)), 1)
    assert cc.counts.acked == 1
    cc.command_long(M.MAV_CMD_DO_CHANGE_SPEED, 0, 20.0, -1)
    cc.on_ack(ack(M.MAV_RESULT_DENIED, (0, 0)), 1)  # MAVLink1: no target fields, taken as ours
    assert cc.counts.refused == 1 and cc.rejected == ["MAV_CMD_DO_CHANGE_SPEED MAV_RESULT_DENIED"]


def test_a_reader_that_could_not_read_does_not_blame_the_autopilot():
    mav = SimpleNamespace(peer=(1, 1), command_long=lambda *a: None, send=lambda *a: None)
    cc = ConfirmedCommands(mav, "uav1", 1.5, 2.0)
    t0 = time.monotonic()
    cc.check(t0)
    cc.command_long(M.MAV_CMD_DO_CHANGE_SPEED, 0, 20.0, -1)
    cc.command_long(M.MAV_CMD_REQUEST_MESSAGE, 2)
    assert cc.check(t0 + 5.0) is None  # 5 s without a check: a stalled process, not a deaf autopilot
    assert cc.counts.unanswered == 0
    for k in range(1, 11):  # checked on time from now on: the ACKs had their 1.5 s after the stall
        cc.check(t0 + 5.0 + 0.1 * k)
    assert cc.counts.unanswered == 0
    for k in range(11, 21):
        cc.check(t0 + 5.0 + 0.1 * k)
    assert cc.counts.unanswered == 2
