import subprocess
import sys


def test_core_imports_numpy_only():
    code = (
        "import sys, rocketid_cli.core.atmosphere, rocketid_cli.core.eom, rocketid_cli.core.aero, "
        "rocketid_cli.core.flight, rocketid_cli.core.sensors, rocketid_cli.core.interp, rocketid_cli.core.rk4\n"
        "bad = [m for m in ('pandas', 'pyarrow', 'typer', 'rich', 'matplotlib') if m in sys.modules]\n"
        "print(','.join(bad))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.strip()
    assert out == "", f"the numeric core pulled in {out}"
