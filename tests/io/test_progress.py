"""The progress meter shared by every long phase."""

import io

from trijax._io._progress import Progress


class Terminal(io.StringIO):
    def isatty(self):
        return True


def test_log_lines_at_each_tenth_and_at_the_end():
    out = io.StringIO()
    bar = Progress("optimise", 50, unit="steps", stream=out)
    for k in range(1, 51):
        bar.update(k, f"best {k}")
    bar.close()
    lines = out.getvalue().splitlines()
    assert len(lines) == 10  # 5, 10, ..., 50; closing at the state just printed adds nothing
    assert lines[0].startswith("optimise [##....") and " 5/50 steps, " in lines[0] and lines[0].endswith("best 5")
    assert "[" + "#" * 24 + "]" in lines[-1] and "50/50 steps" in lines[-1] and "steps/s" in lines[-1]
    bar.close("done: converged")  # a new final status is printed
    last = out.getvalue().splitlines()
    assert len(last) == 11 and last[-1].endswith("done: converged")
    # Stopped between two tenths, the closing line gives where it stopped.
    out = io.StringIO()
    bar = Progress("optimise", 50, unit="steps", stream=out)
    for k in range(1, 8):
        bar.update(k)
    bar.close()
    lines = out.getvalue().splitlines()
    assert len(lines) == 2 and "7/50 steps" in lines[-1]


def test_terminal_rewrites_one_line():
    out = Terminal()
    bar = Progress("sweep", 1000, unit="gaits", stream=out)
    for k in range(100, 1001, 100):
        bar.update(k, f"chunk {k // 100}/10")
    bar.close()
    text = out.getvalue()
    assert text.count("\n") == 1 and text.endswith("\n") and text.startswith("\r")
    # Throttled: far fewer redraws than updates, the last one complete.
    assert text.count("\r") < 10 and "1000/1000 gaits" in text.rsplit("\r", 1)[-1]


def test_disabled_and_resumed():
    out = io.StringIO()
    bar = Progress("x", 10, stream=out, enabled=False)
    bar.update(10)
    bar.close()
    assert out.getvalue() == ""
    # A resumed meter counts from where the run was: no rate before new work.
    bar = Progress("x", 10, stream=out, start=4)
    assert "4/10 steps, starting" in bar.line()
