"""Who may share a ROS domain id: runs under namespaces that do not nest, never a root-namespace run.

The locks live in the temporary directory; the test points it at its own, so nothing it holds
meets a real run's.
"""

from __future__ import annotations

import json
import tempfile
from contextlib import ExitStack
from pathlib import Path

import pytest

from fxts_ros import domain


@pytest.fixture(autouse=True)
def own_lock_dir(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))


def _refused(**kwargs: object) -> str:
    with pytest.raises(RuntimeError) as info, domain.reserve_domain_id(7, **kwargs):  # type: ignore[arg-type]
        pass
    return str(info.value)


def test_namespaced_runs_share_an_id_and_the_root_namespace_never_does() -> None:
    with ExitStack() as held:
        held.enter_context(domain.reserve_domain_id(7, namespace="/robot1", note={"out": "a", "started": 1}))
        held.enter_context(domain.reserve_domain_id(7, namespace="/robot2", note={"out": "b", "started": 2}))
        assert "under /robot1" in _refused(namespace="/robot1")  # the same namespace twice
        assert "in use" in _refused()  # a root-namespace run would record both
        assert "nests with /robot1/arm" in _refused(namespace="/robot1/arm")
        assert sorted(note["out"] for _d, note in domain.live_notes()) == ["a", "b"]  # one note per run
        with domain.reserve_domain_id() as free:  # a free-id search never lands on a shared id
            assert free != 7
    with domain.reserve_domain_id(7), pytest.raises(RuntimeError):
        with domain.reserve_domain_id(7, namespace="/robot1"):
            pass
    assert domain.live_notes() == []  # released: the notes are gone


def test_namespaces_that_differ_only_in_their_separators_have_their_own_locks() -> None:
    assert domain._lock_path(7, "/a_b") != domain._lock_path(7, "/a/b")  # noqa: SLF001
    with domain.reserve_domain_id(7, namespace="/a_b"), domain.reserve_domain_id(7, namespace="/a/c"):
        pass


def test_a_dead_holders_note_does_not_pass_for_the_next_holder() -> None:
    # A launcher killed with SIGKILL leaves its note in the lock file; a later holder without a
    # note of its own (a test's reservation) passed for that dead run, and replay refused its id.
    from fxts_ros import domain

    with domain.reserve_domain_id() as d:
        free = d
    domain._lock_path(free).write_text(json.dumps({"out": "/gone", "scenario": "paper1"}))  # noqa: SLF001
    assert all(d != free for d, _note in domain.live_notes())  # nobody holds it: not live
    with domain.reserve_domain_id(free):
        assert all(d != free for d, _note in domain.live_notes())
        assert domain.live_runs_text(free) is None
