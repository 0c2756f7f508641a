import pkgutil
import subprocess
import sys

import rocketid_cli.core


def test_core_imports_numpy_only():
    # Every module of the numeric core, found on disk, so a new one is covered without a list.
    names = sorted(f"rocketid_cli.core.{m.name}" for m in pkgutil.iter_modules(rocketid_cli.core.__path__))
    assert {"rocketid_cli.core.ukf", "rocketid_cli.core.filter", "rocketid_cli.core.idmodels",
            "rocketid_cli.core.smoother", "rocketid_cli.core.inputs"} <= set(names)
    code = (
        f"import sys, {', '.join(names)}\n"
        "bad = [m for m in ('pandas', 'pyarrow', 'typer', 'rich', 'matplotlib', 'jinja2', 'pint', 'dask') if m in sys.modules]\n"
        "print(','.join(bad))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.strip()
    assert out == "", f"the numeric core pulled in {out}"


def test_the_kernels_run_without_importing_scipy_linalg():
    code = ("import sys, numpy as np\n"
            "from rocketid_cli.core import ukf\n"
            "ukf.solve_k(np.eye(2), np.ones((2, 1)))\n"
            "print('scipy.linalg' in sys.modules)\n"
            "import scipy.linalg\n"
            "print(float(scipy.linalg.solve(np.eye(2), np.ones(2))[0]))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    assert out == ["False", "1.0"]
