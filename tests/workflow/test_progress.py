"""Progress: tqdm behind the old interface, quiet unless someone can see it."""
import io

import pytest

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


@pytest.mark.parametrize("cmd", [["simulate"], ["critical"], ["sweep", "--samples", "4"], ["tune"], ["optimize"],
                                 ["report", "-o", "out"]])
def test_quiet_and_json_turn_the_bar_off_on_every_long_command(cmd):
    from safegrasp.cli import build_parser
    from safegrasp.cli.common import progress_flag
    p = build_parser()
    args = [cmd[0], "paper_stationary", *cmd[1:]]
    assert progress_flag(p.parse_args(args)) is None          # automatic: a terminal only
    assert progress_flag(p.parse_args([*args, "--quiet"])) is False
    assert progress_flag(p.parse_args([*args, "-q"])) is False
    assert progress_flag(p.parse_args([*args, "--json"])) is False


def test_quiet_run_prints_only_its_answer(capsys):
    from safegrasp.cli import main
    assert main(["critical", "paper_stationary", "--set", "sim.dt=1e-4", "--set", "sim.duration=0.05",
                 "--param", "object.com_offset", "--quiet"]) == 0
    out, err = capsys.readouterr()
    assert out.strip() and err == ""
