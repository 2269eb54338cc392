"""The run log never stops a process: a full disk is counted, warned about once, and the
records kept until the disk takes writes again."""

import json
import logging

from cloverleaf.kernel import eventlog
from cloverleaf.kernel.eventlog import EventLog, last_record


def test_records_are_lines_of_json(tmp_path):
    p = tmp_path / "a.jsonl"
    log = EventLog(p, "uav1")
    log.write("replan", t_s=2.0)
    log.close()
    assert json.loads(p.read_text())["event"] == "replan" and last_record(p)["t_s"] == 2.0


def test_a_full_disk_is_counted_warned_once_and_survived(caplog):
    caplog.set_level(logging.WARNING)
    log = EventLog("/dev/full", "uav1")  # every write: ENOSPC
    for i in range(50):
        log.write("replan", i=i)
    log.close()
    assert log.failed_writes == 50
    assert sum("cannot write the run log" in r.message for r in caplog.records) == 1


def test_the_buffer_is_bounded_and_written_when_the_disk_recovers(tmp_path, monkeypatch):
    import builtins

    monkeypatch.setattr(eventlog, "BUFFER_RECORDS", 5)
    monkeypatch.setattr(eventlog, "RETRY_S", 0.0)
    p = tmp_path / "a.jsonl"
    full = {"now": True}

    def disk(path, *args, **kwargs):  # while the disk is full, every file written is /dev/full
        return builtins.open("/dev/full" if full["now"] else path, *args, **kwargs)

    monkeypatch.setattr(eventlog, "open", disk, raising=False)
    log = EventLog(p, "uav1")
    for i in range(8):
        log.write("replan", i=i)
    assert log.failed_writes == 8 and log.lost == 3
    full["now"] = False  # the disk takes writes again
    log.write("replan", i=8)
    log.close()
    kept = [json.loads(line)["i"] for line in p.read_text().splitlines()]
    assert kept == [4, 5, 6, 7, 8] and log.lost == 4  # the newest five, in order


def test_a_log_folder_that_cannot_be_created_is_not_fatal(tmp_path):
    log = EventLog(tmp_path / "no" / "such" / "dir" / "a.jsonl", "sim")
    log.write("final")
    log.close()
    assert log.failed_writes == 1


def test_a_tlog_on_a_full_disk_never_reaches_the_link():
    from cloverleaf.protocol.mavlink.tlog import Tlog

    tlog = Tlog("/dev/full")
    for _ in range(20):
        tlog.write(b"\xfd" + bytes(20))  # buffered writes fail at the latest when the buffer fills
    tlog.write(bytes(1 << 16))  # more than any buffer: this one reaches the device
    tlog.close()
    assert tlog.failed_writes >= 1
