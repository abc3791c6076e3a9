"""motif_rl.progress: tqdm on a TTY, a plain line every N seconds otherwise."""

import io

import pytest

from motif_rl.progress import LineProgress, every_seconds, progress_bar


class FakeClock:
    def __init__(self):
        self.t = 100.0

    def __call__(self) -> float:
        return self.t


class FakeTTY(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_a_tty_gets_a_tqdm_bar():
    from tqdm import tqdm

    stream = FakeTTY()
    bar = progress_bar(range(3), desc="x", stream=stream, dynamic_ncols=True)
    assert isinstance(bar, tqdm)
    assert list(bar) == [0, 1, 2]
    assert "\r" in stream.getvalue()  # redrawn in place


def test_no_tty_prints_a_line_per_interval_while_something_changes():
    out, clock = io.StringIO(), FakeClock()
    bar = progress_bar(total=100, desc="train", unit="step", stream=out, every_s=30, clock=clock)
    assert isinstance(bar, LineProgress)
    bar.update(10)  # t = 0 s: too early
    clock.t += 29.9
    bar.update(10)
    assert out.getvalue() == ""
    clock.t += 0.1  # 30 s after the start: one line
    bar.update(10)
    lines = out.getvalue().splitlines()
    assert lines == ["train: 30/100 step (30%) | 0:30 elapsed, 1 step/s, ~1:10 left"]
    clock.t += 10
    bar.update(5)  # 10 s after that line: nothing
    assert len(out.getvalue().splitlines()) == 1
    clock.t += 60
    bar.refresh()  # changed since the last line and 30 s passed
    bar.refresh()  # nothing changed: no second line
    assert len(out.getvalue().splitlines()) == 2
    bar.set_postfix(loss=0.123456, lr="1e-3")
    clock.t += 30
    bar.refresh()
    assert out.getvalue().splitlines()[-1].endswith("| loss=0.1235, lr=1e-3")
    bar.close()  # nothing changed since the last line: no final line
    assert len(out.getvalue().splitlines()) == 3


def test_iteration_and_the_final_line():
    out, clock = io.StringIO(), FakeClock()
    seen = []
    for i in progress_bar(range(4), desc="eval", stream=out, every_s=30, clock=clock):
        seen.append(i)
        clock.t += 5
    assert seen == [0, 1, 2, 3]
    assert out.getvalue().splitlines() == ["eval: 4/4 it (100%) | 0:20 elapsed, 0.2 it/s | done"]


def test_tqdm_interface_used_by_the_call_sites():
    out, clock = io.StringIO(), FakeClock()
    with progress_bar(total=5, initial=2, desc="pairs", stream=out, every_s=1, clock=clock) as bar:
        bar.reset(total=10)  # restart the clock (demos: when a pair starts)
        bar.n = 4  # set directly, then refresh
        bar.set_postfix_str("attempts=6 success=67%", refresh=False)
        assert out.getvalue() == ""
        clock.t += 2
        bar.refresh()
        bar.set_description("pairs!")
        bar.write("a message")
    lines = out.getvalue().splitlines()
    assert (
        lines[0]
        == "pairs: 4/10 it (40%) | 0:02 elapsed, 2 it/s, ~0:03 left | attempts=6 success=67%"
    )
    assert lines[1] == "a message" and len(lines) == 2  # nothing changed before the close
    bar.close()  # idempotent
    assert len(out.getvalue().splitlines()) == 2


def test_disabled_bars_print_nothing():
    out = io.StringIO()
    for bar_stream in (out, FakeTTY()):
        bar = progress_bar(range(3), stream=bar_stream, disable=True, every_s=0)
        assert list(bar) == [0, 1, 2]
    assert out.getvalue() == ""


def test_the_interval_comes_from_the_environment(monkeypatch):
    monkeypatch.delenv("MOTIF_PROGRESS_EVERY", raising=False)
    assert every_seconds() == 30.0
    monkeypatch.setenv("MOTIF_PROGRESS_EVERY", "5")
    assert every_seconds() == 5.0 and progress_bar(stream=io.StringIO()).every_s == 5.0
    for bad in ("soon", "0", "-3"):
        monkeypatch.setenv("MOTIF_PROGRESS_EVERY", bad)
        with pytest.raises(ValueError, match="MOTIF_PROGRESS_EVERY"):
            every_seconds()
