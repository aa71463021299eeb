"""Fault campaign on the running graph (separate deployment, realtime, 500 Hz, plant
watchdog 200 cycles): each controller process in turn is killed (SIGKILL) or stopped
(SIGSTOP for 0.6 s, longer than the watchdog, then SIGCONT).  Asserted for each fault:

* the applied motor torque is exactly zero after the (max_command_age + 1)-th state the
  joint published after the one the last command answered (that command is applied over
  k -> k+1 and held until max_command_age newer states went out; motor_states shows the
  torque of the period before its stamp): max_command_age + 2 cycles after it, more by the
  ticks the plant skipped if it woke late in between; counted in published states, never
  in wall time, so the bound is exact under any load; the watchdog then latches safe
  torque off;
* safe torque off stays latched after SIGCONT, while the controllers command again,
  until ``~/enable``; then the torque is non-zero again;
* no applied torque is ever non-finite or beyond tau_m_max.

The recorder's kill and recovery is ``test_recorder.py``; the torque node's kill in
lockstep is ``test_safety.py``.  Each test prints the cycles it measured."""

from __future__ import annotations

import signal
import time

import numpy as np
import pytest
from std_srvs.srv import Trigger

from graph_util import PLANT, wait_for
from test_safety import PERIOD_NS, RATE, Stack, cycle

TAU_M_MAX = 100.0
MAX_COMMAND_AGE = 2      # the plant's default
STOP_S = 1.0      # 500 cycles nominal: above the 200-cycle watchdog even at half speed


def call_enable(ros, node: str) -> Trigger.Response:
    c = ros.node.create_client(Trigger, f"{node}/enable")
    try:
        assert c.wait_for_service(timeout_sec=10.0)
        fut = c.call_async(Trigger.Request())
        wait_for(fut.done, 10.0, 0.02, f"{node}/enable to answer")
        return fut.result()
    finally:
        ros.node.destroy_client(c)


def zero_after(st: Stack, k_last_cmd: int) -> tuple[int, int]:
    """Cycles from the last command the joint got until the applied torque is zero for good,
    and the bound: one cycle after the (max_command_age + 1)-th state published after the
    one that command answered (max_command_age + 2 when the plant skipped no tick)."""
    motor = sorted(st.motor_since(k_last_cmd))
    nonzero = [k for k, e in motor if e != 0.0]
    later = sorted({k for k, _ in motor if k > k_last_cmd})
    return ((max(nonzero) + 1) if nonzero else k_last_cmd) - k_last_cmd, later[MAX_COMMAND_AGE] + 1 - k_last_cmd


def assert_bounded(st: Stack) -> None:
    effort = np.array([e for _, e in st.motor_since(0)])
    assert effort.size and np.all(np.isfinite(effort)) and np.max(np.abs(effort)) <= TAU_M_MAX, effort


@pytest.mark.parametrize("victim", ["torque", "impedance"])
@pytest.mark.parametrize("fault", ["SIGKILL", "SIGSTOP"])
def test_a_dead_or_frozen_controller_ends_in_latched_safe_torque_off(procs, ros, tmp_path, victim, fault):
    st = Stack(procs, ros, tmp_path, "realtime")
    st.wait_running(int(1.0 * RATE))
    k0 = st.last_cycle(st.motor)
    assert np.max(np.abs([e for _, e in st.motor_since(k0 - 50)])) > 1.0   # holding against the push
    proc = st.torque if victim == "torque" else st.imp
    if fault == "SIGKILL":
        proc.kill()
        assert proc.wait(5.0) == -signal.SIGKILL
    else:
        proc.popen.send_signal(signal.SIGSTOP)
        time.sleep(STOP_S)
    # the trip latches safe torque off, then counts itself: wait for the count, which
    # comes last (a report between the two has shown safe torque off with no trip yet)
    d = ros.wait_diag(PLANT, lambda d: int(d.get("watchdog_trips", 0)) >= 1, timeout=10.0,
                      what="the plant to report its watchdog trip")
    assert d["safe_torque_off"] is True and d["watchdog_trips"] == 1, d
    # no command comes while it is down; the plant may have taken a last one that the test's
    # own reader missed (a killed process's final sample), so its own newest counts too
    k_last_cmd = max(max(cycle(m) for _, m in ros.snapshot(st.cmds)), round(d["newest_command_stamp_ns"] / PERIOD_NS))
    if fault == "SIGSTOP":
        proc.popen.send_signal(signal.SIGCONT)
        # the controllers command again: fresh stamps arrive, the joint keeps zero torque
        wait_for(lambda: max(cycle(m) for _, m in ros.snapshot(st.cmds)) > k_last_cmd + int(0.2 * RATE), 10.0,
                 0.05, "the controllers to command again after SIGCONT")
        k_cont = st.last_cycle(st.motor)
        wait_for(lambda: st.last_cycle(st.motor) >= k_cont + int(0.5 * RATE), 10.0, 0.05, "half a second more")
        latched = [e for k, e in st.motor_since(k_cont)]
        assert latched and all(e == 0.0 for e in latched), latched[:20]
    n, bound = zero_after(st, k_last_cmd)
    print(f"{victim} {fault}: zero torque {n} cycles after the last command (bound {bound}; "
          f"{MAX_COMMAND_AGE + 2} when no tick was skipped)")
    assert n <= bound, (n, bound)
    assert bound - (MAX_COMMAND_AGE + 2) <= ros.diag_of(PLANT)["missed_ticks"], bound
    assert_bounded(st)
    if fault == "SIGSTOP":   # ~/enable clears the latch: the loop holds against the push again
        # once the thawed controller answers the current state again: until it has worked off
        # what queued while it was stopped its commands are too old, and a watchdog trip
        # after the enable would latch safe torque off once more (seen under a busy core)
        wait_for(lambda: max(cycle(m) for _, m in ros.snapshot(st.cmds)) >= st.last_cycle(st.motor) - 2, 10.0,
                 0.05, "the controllers to answer the current state again")
        res = call_enable(ros, PLANT)
        assert res.success, res.message
        k_en = st.last_cycle(st.motor)
        wait_for(lambda: any(abs(e) > 1.0 for _, e in st.motor_since(k_en)), 10.0, 0.05,
                 "non-zero torque after ~/enable")
        assert_bounded(st)
    assert st.plant.alive(), procs.describe()
