"""Progress bars: a redraw per update on a terminal, a line now and then in a log."""

import io

from xview.io import progress


def test_in_a_log_the_bars_redraw_at_most_once_a_minute_and_lightnings_once_an_epoch(monkeypatch):
    log = io.StringIO()
    monkeypatch.setattr(progress.sys, "stderr", log)  # not a terminal
    b = progress.bar(total=1000, file=log)
    for _ in range(1000):
        b.update(1)
    b.close()
    assert log.getvalue().count("\r") <= 3  # the first draw and the last, not one a step
    assert progress.ProgressBar(refresh_rate=10).refresh_rate >= 10**9


def test_on_a_terminal_lightnings_bar_keeps_its_refresh_rate(monkeypatch):
    monkeypatch.setattr(progress, "interactive", lambda: True)
    assert progress.ProgressBar(refresh_rate=10).refresh_rate == 10
