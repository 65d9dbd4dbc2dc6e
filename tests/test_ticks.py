"""ByTick: the newest message at or before a tick, resets and pruning."""

from common.ticks import ByTick


def test_at_or_before_gives_the_newest_not_later_message() -> None:
    h: ByTick[str] = ByTick()
    for tick in (3, 4, 6):
        h.add(tick, f"t{tick}")
    assert h.at_or_before(5) == "t4"
    assert h.at_or_before(6) == "t6"
    assert h.at_or_before(2) is None
    assert h.newest() == "t6" and 4 in h and 5 not in h


def test_ticks_going_back_forget_the_earlier_run() -> None:
    h: ByTick[str] = ByTick()
    h.add(40, "old")
    h.add(0, "new")
    assert h.at_or_before(40) == "new" and 40 not in h


def test_old_messages_are_dropped_but_the_newest_old_one_is_kept() -> None:
    h: ByTick[str] = ByTick(keep=8)
    h.add(10, "footsteps")  # a stream sent only when it changes
    for tick in range(11, 31):
        h.add(tick, f"t{tick}")
    assert 11 not in h and 20 not in h and 21 in h
    assert h.at_or_before(21) == "t21"  # the newest message older than the kept window
    assert len([t for t in range(0, 31) if t in h]) == 10
