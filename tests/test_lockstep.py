"""The lockstep input rule (common/lockstep.py): tick k reads tick k − 1, never newer."""

from __future__ import annotations

from common.lockstep import Lockstep, arrived, read
from common.ticks import ByTick


def _stream(*ticks: int) -> ByTick[str]:
    stream: ByTick[str] = ByTick()
    for tick in ticks:
        stream.add(tick, f"t{tick}")
    return stream


def test_a_tick_reads_the_tick_before_even_when_a_newer_message_is_in() -> None:
    for rule in (Lockstep(own_first=True), Lockstep(own_first=False)):
        rule.handled(4)
        basis = rule.basis(5)
        assert basis == 4
        stream = _stream(3, 4, 5)  # the sender already finished tick 5
        assert arrived(stream, basis) and read(stream, basis) == "t4"


def test_a_missing_message_of_the_tick_before_is_waited_for_unless_none_will_come() -> None:
    stream = _stream(3)
    assert not arrived(stream, 4)
    assert arrived(stream, 4, coming=False)  # its sender is gone or did not sense on 4
    assert read(stream, 4) == "t3"  # then its newest from before stands in


def test_a_downstream_receiver_reads_its_first_ticks_own_messages() -> None:
    rule = Lockstep(own_first=True)
    assert rule.basis(0) == 0  # the start
    rule.handled(0)
    assert rule.basis(1) == 0
    rule.handled(40)
    assert rule.basis(7) == 7  # a simulator reset: no tick 6 was handled
    assert Lockstep(own_first=True).basis(120) == 120  # a restart mid-run


def test_a_peer_never_reads_its_own_tick_and_nothing_at_tick_0() -> None:
    rule = Lockstep(own_first=False)
    assert rule.basis(0) == -1
    stream = _stream(0)  # the partner's tick 0 is in before ours
    assert arrived(stream, -1) and read(stream, -1) is None
    assert rule.basis(120) == 119  # a restart mid-run still reads the tick before


def test_real_time_reads_the_latest_and_never_waits() -> None:
    for rule in (Lockstep(own_first=True), Lockstep(own_first=False)):
        rule.handled(4)
        assert rule.basis(5, realtime=True) is None
    stream = _stream(3, 4, 5)
    assert arrived(stream, None) and read(stream, None) == "t5"
    assert read(ByTick[str](), None) is None
