"""The recorder's de-duplication while two subscriptions of one topic receive (no ROS: the keys
are what DDS gives each message, its source timestamp and publication sequence number)."""

from __future__ import annotations

from fxts_bag import subscriptions
from fxts_bag.subscriptions import DEDUPE_MARGIN_NS, Dedupe

S = 1_000_000_000


def _written(d: Dedupe, keys: list[tuple[int, int]]) -> list[tuple[int, int]]:
    return [k for k in keys if d.first_copy(*k)]


def test_each_message_is_written_once_whichever_subscription_takes_it_first() -> None:
    d = Dedupe()
    old = [(S + k, k) for k in range(100)]
    new = [(S + k, k) for k in range(50, 150)]  # the new subscription matched half-way
    # Interleaved as two drains take them: the copies come in any order.
    taken = _written(d, old[:70]) + _written(d, new[:40]) + _written(d, old[70:]) + _written(d, new[40:])
    assert sorted(taken) == sorted(set(old) | set(new))
    assert not d.done


def test_after_retirement_keys_are_only_looked_up_until_a_newer_message_ends_it() -> None:
    d = Dedupe()
    _written(d, [(S + k, k) for k in range(10)])
    d.retired()
    assert d.end_ns == S + 9 + DEDUPE_MARGIN_NS
    assert not d.first_copy(S + 5, 5)  # a late copy the retired subscription had delivered
    assert d.first_copy(S + 20, 20) and not d.done  # new, not yet past the margin
    assert (S + 20, 20) not in d.keys  # nothing is kept any more
    assert d.first_copy(S + 10 + DEDUPE_MARGIN_NS, 21) and d.done  # no copy can come any more


def test_a_second_resubscription_keeps_the_keys_and_keys_again() -> None:
    d = Dedupe()
    _written(d, [(S, 0)])
    d.retired()
    d.resubscribed()
    assert d.end_ns is None and not d.done
    assert not d.first_copy(S, 0)
    assert d.first_copy(S + 1, 1) and (S + 1, 1) in d.keys


def test_the_key_set_is_pruned_to_the_window(monkeypatch) -> None:
    monkeypatch.setattr(subscriptions, "DEDUPE_PRUNE_AT", 100)
    d = Dedupe()
    step = subscriptions.DEDUPE_WINDOW_NS // 50  # 50 keys span the window
    _written(d, [(S + k * step, k) for k in range(101)])
    assert len(d.keys) <= 52 and (S + 100 * step, 100) in d.keys
    assert (S, 0) not in d.keys
