"""util/workers.py: tasks give the same results here and in spawned workers; closing stops the workers."""
import operator
import sys
import time

import pytest

from safegrasp.errors import DesignError
from safegrasp.util import workers


def _args(i):
    return (i, i + 1)


def test_tasks_in_this_process_and_in_workers_agree():
    here = dict(workers.run_tasks(operator.mul, list(range(6)), _args, workers=0))
    there = dict(workers.run_tasks(operator.mul, list(range(6)), _args, workers=2))
    assert here == there == {i: i * (i + 1) for i in range(6)}


def test_inline_computes_here_and_nothing_to_do_starts_nothing(monkeypatch):
    seen = []
    out = list(workers.run_tasks(operator.mul, [2, 5], _args, workers=0, inline=lambda i: seen.append(i) or -i))
    assert out == [(2, -2), (5, -5)] and seen == [2, 5]
    monkeypatch.setattr(workers, "spawn_pool", lambda n: pytest.fail("a pool for no task"))
    assert list(workers.run_tasks(operator.mul, [], _args, workers=4)) == []


def test_closing_the_generator_stops_the_workers(monkeypatch):
    pools = []
    spawn = workers.spawn_pool
    monkeypatch.setattr(workers, "spawn_pool", lambda n: pools.append(spawn(n)) or pools[-1])
    gen = workers.run_tasks(operator.mul, list(range(20)), _args, workers=2)
    next(gen)
    procs = list(pools[0]._processes.values())
    assert procs and all(p.is_alive() for p in procs)
    gen.close()                                              # an interrupt or an error in the caller
    deadline = time.monotonic() + 30.0
    while any(_running(p) for p in procs) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not any(_running(p) for p in procs)


def _running(p):
    """Whether worker ``p`` still runs, asked of the OS: the pool's own thread reaps its stopped workers, and
    ``Process.is_alive`` of a process reaped by another thread stays True (its waitpid finds no child)."""
    try:
        with open(f"/proc/{p.pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] != "Z"      # a zombie has exited, not yet reaped
    except FileNotFoundError:
        return False                                                   # exited and reaped
    except OSError:                                                    # no /proc (not Linux)
        return p.is_alive()


def test_dask_missing_is_one_line(monkeypatch):
    monkeypatch.setitem(sys.modules, "distributed", None)
    with pytest.raises(DesignError) as e:
        workers.connect_dask("tcp://127.0.0.1:1", 1.0)
    assert "safegrasp[cluster]" in str(e.value) and "\n" not in str(e.value)
