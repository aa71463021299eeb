"""Gain hand-over between the executor thread and the cycle thread."""

import threading

from svea_control.runtime import Handover


def test_take_returns_the_newest_offer_once():
    h: Handover[int] = Handover()
    assert h.take() is None
    h.offer(1)
    h.offer(2)
    assert h.pending
    assert h.take() == 2
    assert h.take() is None and not h.pending


def test_no_offer_is_lost_while_the_cycle_takes_concurrently():
    # An offer that lands while the cycle takes the previous one must be delivered
    # at a later take (a read-then-clear would drop it).
    h: Handover[int] = Handover()
    n = 20000
    taken: list[int] = []
    done = threading.Event()

    def cycle():
        while not done.is_set():
            v = h.take()
            if v is not None:
                taken.append(v)
        v = h.take()
        if v is not None:
            taken.append(v)

    t = threading.Thread(target=cycle)
    t.start()
    for i in range(n):
        h.offer(i)
    done.set()
    t.join()
    assert taken, "the cycle took nothing"
    assert taken[-1] == n - 1, "the last change never reached the cycle"
    assert all(a < b for a, b in zip(taken, taken[1:])), "a value was delivered twice or out of order"
