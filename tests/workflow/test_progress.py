"""Progress: tqdm behind the old interface, quiet unless someone can see it."""
import io

from safegrasp.util.progress import Progress, interactive


def test_quiet_when_not_interactive():
    s = io.StringIO()
    assert not interactive(s)
    with Progress(3, "work", stream=s) as p:
        p.update(1, note="a")
        p.total += 1
        p.update(3)
    assert s.getvalue() == "" and p.n == 4 and p.total == 4 and p.note == "a"


def test_bar_when_enabled():
    s = io.StringIO()
    with Progress(2, "work", enabled=True, stream=s) as p:
        p.update(0, note="starting")
        p.update(1, note="half")
        p.total = 3
        p.update(2)
    out = s.getvalue()
    assert "work" in out and "3/3" in out and "half" in out


def test_unknown_total_and_disabled():
    s = io.StringIO()
    with Progress(None, "count", enabled=False, stream=s) as p:
        p.update(5)
    assert s.getvalue() == "" and p.n == 5 and p.total is None
