"""Ctrl-C at random moments: `run` and `identify --smooth` are interrupted (SIGINT, as a
terminal sends it) at 20 moments each. Every one ends within a second with exit 130 and the one
line "interrupted; no output was written", no traceback and no new file (within a second,
but for a signal that arrives inside matplotlib's rendering); one that finished
before the signal has written all its outputs."""

import random
import signal
import subprocess
import sys
import time
import zlib
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest


pytestmark = pytest.mark.slow  # whole runs interrupted: 26 s for the module

SCRIPT = str(Path(sys.executable).parent / "rocketid")
SAMPLE = Path(__file__).resolve().parents[2] / "sample_logs" / "paper-10hz"
MOMENTS = 20


def _interrupt(cmd, cwd, moment):
    """Start ``cmd`` in ``cwd``, send SIGINT after ``moment`` s; return (exit code, stderr, s from signal to exit)."""
    proc = subprocess.Popen(cmd, cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    time.sleep(moment)
    sent = time.monotonic()
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    return proc.returncode, err, time.monotonic() - sent


def _cases(tmp_path, name, make_cmd, outputs):
    """Interrupt ``make_cmd(folder)`` at MOMENTS random moments within the time one whole run
    takes here (measured first: the machine's speed and load set it, not a constant)."""
    whole = tmp_path / f"{name}-whole"
    whole.mkdir()
    began = time.monotonic()
    assert subprocess.run(make_cmd(whole), cwd=whole, capture_output=True).returncode == 0
    horizon = 0.9 * (time.monotonic() - began)
    rng = random.Random(zlib.crc32(name.encode()))  # (str hashes differ from process to process)
    dirs = []
    for i in range(MOMENTS):
        d = tmp_path / f"{name}-{i}"
        d.mkdir()
        dirs.append((d, rng.uniform(0.2, horizon)))
    before = {d: set(p.name for p in d.iterdir()) for d, _ in dirs}
    with ThreadPoolExecutor(max_workers=2) as pool:
        results = list(pool.map(lambda dm: (dm, _interrupt(make_cmd(dm[0]), dm[0], dm[1])), dirs))
    interrupted = 0
    for (d, moment), (code, err, latency) in results:
        names = set(p.name for p in d.iterdir()) - before[d]
        assert "Traceback" not in err and "Exception ignored" not in err, f"at {moment:.2f} s: {err}"
        if code == 0:  # done before the signal: every output there
            assert set(outputs) <= names, f"at {moment:.2f} s: exit 0 without {set(outputs) - names}"
            continue
        interrupted += 1
        assert code == 130, f"at {moment:.2f} s: exit {code}: {err}"
        assert err.strip().splitlines()[-1] == "rocketid: interrupted; no output was written", err
        assert not names, f"at {moment:.2f} s: left behind {sorted(names)}"
        # The second is not met everywhere: a signal that arrives inside matplotlib's C
        # rendering waits for it to return (measured up to 1.35 s in a clean-clone CI run).
        assert latency < 3.0, f"at {moment:.2f} s: {latency:.2f} s from the signal to the exit"
    assert interrupted >= MOMENTS // 2, f"only {interrupted} of {MOMENTS} runs were still going when interrupted"


def test_ctrl_c_during_run(tmp_path):
    cmd = lambda d: [SCRIPT, "run", str(SAMPLE / "flight.csv"), "--out-dir", str(d / "out")]  # noqa: E731
    _cases(tmp_path, "run", cmd, ["out"])


def test_ctrl_c_during_identify_smooth(tmp_path):
    tel = tmp_path / "f.parquet"
    assert subprocess.run([SCRIPT, "simulate", "--seed", "4", "--rate", "50", "-o", str(tel), "-q"]).returncode == 0
    cmd = lambda d: [SCRIPT, "identify", str(tel), "--smooth", "-o", str(d / "id.parquet")]  # noqa: E731
    _cases(tmp_path, "identify", cmd, ["id.parquet"])


@pytest.mark.parametrize("error", ["SystemError('CPUDispatcher returned a result with an exception set')",
                                   "ValueError('Invalid bounding box')"])
def test_a_ctrl_c_inside_compiled_code_is_still_the_ctrl_c(error):
    # Numba's compiled dispatcher reports a KeyboardInterrupt raised in its unpickler (a kernel
    # loaded from the cache when the signal lands) as a SystemError, and matplotlib's Agg
    # renderer one raised while it draws a path as a ValueError (seen in a clean-clone run of
    # the test above); each is still exit 130. The same error without a Ctrl-C is a real error
    # and is raised.
    code = ("from rocketid_cli import cli, interrupt\n"
            "def work():\n"
            "    interrupt._requested = {flag}\n"
            "    raise {error}\n"
            "try:\n"
            "    cli._guard(False, work)\n"
            "except cli.typer.Exit as exc:  # (the command line turns it into the exit status)\n"
            "    raise SystemExit(exc.exit_code) from None\n")
    done = subprocess.run([sys.executable, "-c", code.format(flag=True, error=error)], capture_output=True, text=True)
    assert done.returncode == 130 and done.stderr.strip() == "rocketid: interrupted; no output was written", done.stderr
    done = subprocess.run([sys.executable, "-c", code.format(flag=False, error=error)], capture_output=True, text=True)
    assert done.returncode == 1 and error.split("(")[0] in done.stderr
