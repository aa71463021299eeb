"""svea_control.rt: SCHED_FIFO and affinity applied to the calling thread only."""

from __future__ import annotations

import os
import threading

import pytest

from svea_control.rt import RealtimeError, apply_realtime, current_policy


def _in_thread(fn):
    out: dict = {}

    def run() -> None:
        try:
            out["value"] = fn()
        except Exception as exc:  # noqa: BLE001 - handed back to the test
            out["error"] = exc
    t = threading.Thread(target=run)
    t.start()
    t.join()
    return out


def test_default_is_a_no_op() -> None:
    before = current_policy()
    assert apply_realtime(0, ()) == "default scheduling"
    assert current_policy() == before


def test_bad_priority_names_the_setting() -> None:
    with pytest.raises(RealtimeError, match=r"rt_priority 500: SCHED_FIFO allows 1\.\.99"):
        apply_realtime(500)


def test_bad_cpu_names_the_setting() -> None:
    with pytest.raises(RealtimeError, match=r"cpu_affinity \[4096\]"):
        apply_realtime(0, [4096])


def test_affinity_applies_to_the_calling_thread_only() -> None:
    cpu = min(os.sched_getaffinity(0))
    main_before = current_policy()
    out = _in_thread(lambda: (apply_realtime(0, [cpu]), current_policy()))
    assert "error" not in out, out.get("error")
    text, (_, _, cpus) = out["value"]
    assert text == f"pinned to CPU {cpu}"
    assert cpus == frozenset({cpu})
    assert current_policy() == main_before


def test_fifo_in_a_thread_or_a_clear_refusal() -> None:
    """Root (as on these machines and most robot PCs with rtprio limits) gets FIFO;
    an unprivileged user gets a RealtimeError that says what is needed."""
    main_before = current_policy()
    out = _in_thread(lambda: (apply_realtime(10), current_policy()))
    if "error" in out:
        assert isinstance(out["error"], RealtimeError)
        assert "CAP_SYS_NICE" in str(out["error"])
        return
    text, (policy, prio, _) = out["value"]
    assert text == "SCHED_FIFO 10"
    assert (policy, prio) == (os.SCHED_FIFO, 10)
    assert current_policy() == main_before  # the test's own thread is untouched
