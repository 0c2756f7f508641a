import io

from rocketid_cli.progress import Progress


def _plain(**kw):
    stream = io.StringIO()  # not a terminal: plain lines, no bar
    p = Progress("identify", stream=stream, **kw)
    return p, stream


def test_plain_lines_off_a_terminal_then_done():
    p, stream = _plain()
    p.after, p.every = 0.0, 0.0
    with p:
        p(0.25, "t = 10.0 s")
        p(0.75)
    assert stream.getvalue() == "identify: t = 10.0 s\nidentify: 75%\nidentify: done\n"


def test_quick_work_prints_nothing_and_quiet_prints_nothing():
    p, stream = _plain()
    with p:  # the default: no line before a second has passed
        p(0.5, "halfway")
    assert stream.getvalue() == ""
    p, stream = _plain(quiet=True)
    p.after, p.every = 0.0, 0.0
    with p:
        p(0.5, "halfway")
    assert stream.getvalue() == ""


def test_no_done_line_after_an_error():
    p, stream = _plain()
    p.after, p.every = 0.0, 0.0
    try:
        with p:
            p(0.1, "started")
            raise ValueError("boom")
    except ValueError:
        pass
    assert stream.getvalue() == "identify: started\n"
