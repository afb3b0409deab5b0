"""The stamp matcher and the burst counter of the cycle protocol (spas_control.streams) with
stamps a reader can follow: one cycle = 15 (ns, to keep the numbers small)."""

import pytest

from spas_control.streams import BurstCounter, Match, StampSync

P = 15  # one cycle


def test_a_stamp_is_matched_once_every_required_channel_has_it_in_any_order():
    sync = StampSync(("js", "w"))
    assert sync.add("w", 2 * P, "w2") == []  # the wrench of sample 2 overtakes its joint state
    assert sync.add("js", P, "j1") == []
    assert sync.add("js", 2 * P, "j2") == [Match(2 * P, {"js": "j2", "w": "w2"})]
    # sample 1 lacked its wrench: dropped when the newer sample 2 was matched, and counted
    assert sync.pending == {} and sync.dropped == 1 and sync.dropped_missing == {"w": 1}
    assert sync.add("w", P, "late") == []  # older than the last match: nobody asks for it
    assert sync.last_ns == 2 * P and sync.pending == {}


def test_a_re_sent_sample_is_a_repeat_once_per_resend():
    every = StampSync(("js", "w"))  # default: a repeat once every channel came again
    every.add("js", P, 1)
    every.add("w", P, 2)
    assert every.add("js", P, 1) == []
    assert every.add("w", P, 2) == [Match(P, {"js": 1, "w": 2}, repeat=True)]
    on_w = StampSync(("js", "w"), repeat_on="w")  # the wrench alone answers it again
    on_w.add("js", P, 1)
    on_w.add("w", P, 2)
    assert on_w.add("js", P, 1) == []
    assert on_w.add("w", P, 2) == [Match(P, {}, repeat=True)]
    assert on_w.add("w", P, 2) == [Match(P, {}, repeat=True)]


def test_a_missing_channel_holds_the_stamp_until_it_is_pruned():
    sync = StampSync(("js", "w", "ref"), keep_ns=10 * P)
    for k in range(1, 13):  # no reference ever comes
        sync.add("js", k * P, k)
        sync.add("w", k * P, k)
    # kept: stamps no more than 10 cycles behind the newest (12): 2 ... 12
    assert sorted(sync.pending) == [k * P for k in range(2, 13)]
    assert sync.dropped == 1 and sync.dropped_missing == {"ref": 1}
    assert sync.add("ref", 2 * P, "r2") == [Match(2 * P, {"js": 2, "w": 2, "ref": "r2"})]


def test_keep_bounds_the_stamps_kept():
    sync = StampSync(("js", "w"), keep=3)
    for k in range(1, 6):
        sync.add("js", k * P, k)
    assert sorted(sync.pending) == [3 * P, 4 * P, 5 * P] and sync.dropped == 2


def test_realtime_releases_an_incomplete_stamp_after_stale_cycles():
    sync = StampSync(("a", "b"), stale_ns=3 * P)
    for k in range(1, 4):  # b is silent
        assert sync.add("a", k * P, k) == []
    (m,) = sync.add("a", 4 * P, 4)  # sample 1 is now 3 cycles behind the newest
    assert (m.stamp_ns, m.values, m.missing) == (P, {"a": 1}, ("b",))


def test_a_look_up_buffer_never_matches_and_finds_the_newest_at_or_before():
    hist = StampSync(("ref", "est"), required=(), keep_ns=10 * P)
    assert hist.add("ref", P, "r1") == [] and hist.add("est", P, "e1") == []
    hist.add("ref", 3 * P, "r3")
    assert hist.latest("ref", 3 * P) == (3 * P, "r3")
    assert hist.latest("ref", 3 * P, before=True) == (P, "r1")
    assert hist.latest("est", 2 * P) == (P, "e1") and hist.latest("est", 0) is None


def test_bad_channels_are_refused():
    with pytest.raises(ValueError, match="distinct"):
        StampSync(("a", "a"))
    with pytest.raises(ValueError, match=r"\['c'\] not among"):
        StampSync(("a", "b"), required=("c",))
    with pytest.raises(ValueError, match="channel"):
        StampSync(("a",)).add("b", 0, 1)


def test_a_burst_says_log_once_and_ends_at_an_accepted_input():
    b = BurstCounter()
    assert b.reject("nan", "wrench") and b.ongoing  # the first of a burst: log it
    assert not b.reject("inf", "wrench") and not b.reject("frame", "frame")  # counted only
    assert (b.total, b.run, b.by_cause) == (3, 3, {"wrench": 2, "frame": 1})
    assert (b.first_reason, b.last_reason) == ("nan", "frame")
    assert b.accept() == 3 and not b.ongoing and b.run == 0 and b.total == 3
    assert b.accept() == 0  # no burst to end
    assert b.reject("nan")  # a new burst is logged again


def test_a_burst_of_length_3_trips_once_at_its_third_reject():
    b = BurstCounter(3)
    assert [b.reject("nan"), b.reject("nan")] == [False, False] and not b.ongoing
    assert b.reject("nan") and b.ongoing  # the 3rd consecutive reject
    assert not b.reject("nan") and b.ongoing  # said once per burst
    b.accept()
    assert not b.ongoing and b.total == 4
    assert not b.reject("nan") and not b.reject("nan")  # a new burst counts from 1
    with pytest.raises(ValueError):
        BurstCounter(0)
