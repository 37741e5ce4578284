"""How the tests share the machine (anat_description.testing): the order and the locks."""

from __future__ import annotations

import fcntl
import threading
import time
from pathlib import Path
from types import SimpleNamespace

import pytest

from anat_description.testing import (
    GATE_LOCK,
    REALTIME_GROUP,
    machine_shared,
    pytest_collection_modifyitems,
    realtime_test,
    starved_test,
)

#: [s] how long a test here waits for a thread that should get through at once; it
#: fails loudly past that (no thread is ever waited for by time otherwise).
WAIT_S = 10.0


class Item(SimpleNamespace):
    """A collected test as the policy sees it: its parameters and its markers."""

    def __init__(self, name: str, **params: object) -> None:
        """A test ``name`` with the parameters ``params``."""
        super().__init__(name=name, callspec=SimpleNamespace(params=params), markers=[])

    def add_marker(self, marker: pytest.MarkDecorator) -> None:
        """As pytest's Item: the mark is the item's."""
        self.markers.append(marker.mark)


def test_real_time_tests_come_first_in_their_group():
    """The real-time safety tests first and in one xdist group, the starved ones first."""
    items = [Item('lockstep'), Item('quiet', host='quiet'), Item('pure'),
             Item('kills', starved=True), Item('kills_quiet', starved=False)]
    pytest_collection_modifyitems(items)  # type: ignore[arg-type]
    assert [i.name for i in items] == ['kills', 'quiet', 'kills_quiet', 'lockstep', 'pure']
    for item in items:
        groups = [m.args[0] for m in item.markers if m.name == 'xdist_group']
        assert groups == ([REALTIME_GROUP] if realtime_test(item) else []), item.name
    assert [starved_test(i) for i in items] == [True, False, False, False, False]


def _holder(item: Item, folder: Path, next_item: Item | None = None
            ) -> tuple[threading.Thread, threading.Event, threading.Event]:
    """A thread that takes ``item``'s share, sets ``inside``, and leaves on ``leave``.

    ``next_item``: the test that runs next in the same process, as pytest says it.
    """
    inside, leave = threading.Event(), threading.Event()

    def hold() -> None:
        with machine_shared(item, folder, next_item):
            inside.set()
            leave.wait(WAIT_S)

    thread = threading.Thread(target=hold, daemon=True)
    thread.start()
    return thread, inside, leave


def _closed(gate: Path) -> bool:
    """Whether someone holds ``gate`` exclusively now (a shared try fails)."""
    with gate.open('a') as lock:
        try:
            fcntl.flock(lock, fcntl.LOCK_SH | fcntl.LOCK_NB)
        except BlockingIOError:
            return True
        fcntl.flock(lock, fcntl.LOCK_UN)
        return False


def _wait_closed(gate: Path) -> None:
    """Wait until someone holds ``gate`` exclusively (a shared try fails)."""
    deadline = time.monotonic() + WAIT_S
    while time.monotonic() < deadline:
        if gate.exists() and _closed(gate):
            return
        time.sleep(0.001)
    raise AssertionError(f'{gate} was not closed within {WAIT_S} s')


def test_tests_share_the_machine_but_a_starved_one_has_it_alone(tmp_path):
    """Two plain tests and a quiet real-time one side by side; a starved one alone.

    The starved test waits for the tests running, and no test starts while it waits
    (the gate), though their shares would be compatible with the one still running.
    """
    a, a_in, a_leave = _holder(Item('lockstep'), tmp_path)
    b, b_in, b_leave = _holder(Item('quiet', host='quiet'), tmp_path)
    assert a_in.wait(WAIT_S) and b_in.wait(WAIT_S)  # side by side
    b_leave.set()
    b.join(WAIT_S)
    starved, s_in, s_leave = _holder(Item('kills', starved=True), tmp_path)
    _wait_closed(tmp_path / GATE_LOCK)  # it waits for the running test, the gate closed
    assert not s_in.is_set()
    late, late_in, late_leave = _holder(Item('pure'), tmp_path)  # waits behind it
    a_leave.set()
    assert s_in.wait(WAIT_S)
    assert not late_in.is_set()  # alone
    s_leave.set()
    assert late_in.wait(WAIT_S)
    late_leave.set()
    for thread in (a, starved, late):
        thread.join(WAIT_S)
        assert not thread.is_alive()


def test_real_time_tests_run_one_at_a_time(tmp_path):
    """A second real-time test waits for the first; a plain one runs beside it."""
    first, f_in, f_leave = _holder(Item('quiet', host='quiet'), tmp_path)
    assert f_in.wait(WAIT_S)
    second, s_in, s_leave = _holder(Item('kills_quiet', starved=False), tmp_path)
    plain, p_in, p_leave = _holder(Item('pure'), tmp_path)
    assert p_in.wait(WAIT_S)  # a plain test runs beside a quiet real-time one
    assert not s_in.is_set()
    f_leave.set()
    assert s_in.wait(WAIT_S)
    s_leave.set()
    p_leave.set()
    for thread in (first, second, plain):
        thread.join(WAIT_S)
        assert not thread.is_alive()


def test_starved_tests_in_a_row_keep_the_machine_between_them(tmp_path):
    """A starved test followed by a starved one keeps the machine; the last gives it back.

    The rest of the suite waits for the machine once for the starved tests in a row, not
    between each two: a plain test that asks for it meanwhile gets it after the last.
    """
    first, f_in, f_leave = _holder(Item('kills', starved=True), tmp_path,
                                   Item('stall', host='starved'))
    assert f_in.wait(WAIT_S)
    plain, p_in, p_leave = _holder(Item('pure'), tmp_path)
    f_leave.set()
    first.join(WAIT_S)
    assert not first.is_alive() and _closed(tmp_path / GATE_LOCK)  # still held
    assert not p_in.is_set()
    last, l_in, l_leave = _holder(Item('stall', host='starved'), tmp_path,
                                  Item('quiet', host='quiet'))
    assert l_in.wait(WAIT_S)
    assert not p_in.is_set()
    l_leave.set()
    assert p_in.wait(WAIT_S)  # given back after the last of the row
    p_leave.set()
    for thread in (last, plain):
        thread.join(WAIT_S)
        assert not thread.is_alive()
