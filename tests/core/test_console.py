"""core.console: the progress meter's percentage, rate and ETA, in place on a terminal, plain lines elsewhere."""
from __future__ import annotations

import io

from core.console import Console, Meter, MeterLine, format_duration


class Clock:
    def __init__(self):
        self.t = 0.0

    def __call__(self):
        return self.t


class Terminal(io.StringIO):
    def isatty(self):
        return True


class Rank:
    def __init__(self, rank):
        self.rank = rank


def test_meter_line_says_how_far_how_fast_and_how_long_still():
    clock = Clock()
    m = Meter(500.0, "s simulated", every_s=10.0, clock=clock)
    clock.t = 40.0                                    # 40 s of wall time for 100 of 500 simulated seconds
    line = m.line(100.0, "integrator")
    assert isinstance(line, MeterLine)
    # 20 %, 2.5 s/s, the remaining 400 s at that rate: 160 s
    assert line == "integrator:  20.0 % (100 of 500 s simulated), 2.5 s simulated/s, ETA 2 min 40 s"
    assert m.line(500.0).endswith("ETA 0 s")
    assert [format_duration(s) for s in (4.4, 61, 7322, float("inf"))] == ["4 s", "1 min 01 s", "2 h 02 min", "?"]


def test_meter_lines_are_due_every_interval_and_at_the_end():
    clock = Clock()
    m = Meter(100, every_s=10.0, clock=clock)
    due = []
    for k in range(101):
        clock.t = 0.3 * k                             # 30 s for the loop: lines at 0, 10.2, 20.4 s and the end
        due.append(m.due(k))
    assert [k for k, d in enumerate(due) if d] == [0, 34, 68, 100]


def test_console_rewrites_meter_lines_in_place_on_a_terminal_only():
    clock = Clock()
    m = Meter(10, clock=clock)
    clock.t = 1.0
    tty = Terminal()
    con = Console(Rank(0), stream=tty)
    con.progress(m.line(5))
    con.progress(m.line(6))
    con.progress("reduction done")
    text = tty.getvalue()
    assert text.count("\r\x1b[2K") == 2 and text.count("\n") == 2     # two in place, ended, then a plain line
    assert text.endswith("reduction done\n")
    log = io.StringIO()                                                # a log file or a pipe: plain lines
    con = Console(Rank(0), stream=log)
    con.progress(m.line(5))
    con.progress(m.line(6))
    assert "\r" not in log.getvalue() and "\x1b" not in log.getvalue() and log.getvalue().count("\n") == 2
    other = io.StringIO()                                              # under MPI: rank 0 only
    Console(Rank(1), stream=other).progress(m.line(5))
    assert other.getvalue() == ""
