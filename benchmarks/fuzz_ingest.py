"""Fuzz `rocketid ingest`: mutate sample and real logs, their column maps and vehicle files, and
count what the command does with each.

    python benchmarks/fuzz_ingest.py [--cases 3000] [--seed 1] [--logs DIR ...]

Each case copies a log with its map and vehicle (the bundled samples, a StratoLogger and an
Eggtimer export, the first 3000 lines of each real log in ../shared/flight_logs with the maps
and vehicles of tests/real where that folder is here, and any `flight.csv` + `map.toml` +
`vehicle.toml` folders given with --logs; the recognised formats are run without a map), applies one to three random mutations
(random bytes, truncation, deleted, repeated or swapped lines and columns, unit strings,
huge and non-finite values, encodings, broken TOML, renamed or missing keys) and runs
`rocketid ingest` in-process. Outcomes:

- ok: exit 0, a telemetry file written;
- refused: exit 2 with one line on stderr that starts "rocketid: " and names a file, and no
  output file;
- defect: anything else (a traceback, another exit status, several lines, an output left
  behind by a refusal, an input changed).

It prints the counts and the first defects, and exits 1 if there was any.
"""

from __future__ import annotations

import argparse
import random
import shutil
import sys
import tempfile
import traceback
from pathlib import Path

from typer.testing import CliRunner

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # testbed, run as a script

from rocketid_cli.cli import app

SAMPLES = Path(__file__).resolve().parents[1] / "rocketid_cli" / "sample_logs"
UNITS = ["", "m/", "1/0", "__import__('os')", "kg", "ft**2", "degC", "K", "s/s", "1e400 m", "-ft", "m" * 5000, "g g", "rad/s",
         "mph", "hPa", "Pa", "lb", "mg", "deg", "ms", "us", "h", "nan m", "inf s", "(", "m)", "'m'", "m\x00", "méter"]
TOML_VALUES = ["-1", "0", "1e400", "nan", "inf", "-inf", '"x"', "[]", "[1, 2]", "true", "{}", "1e-300"]
VALUES = ["1e308", "-1e308", "inf", "-inf", "nan", "", "  ", "1e-320", "0x1F", "1,5", "١٢", "NULL", "true", "9" * 400]


def _lines(text):
    return text.splitlines(keepends=True)


def _damage(data: bytes, kind: str, rng: random.Random, most: int) -> bytes:
    """Flip up to ``most`` random bytes, or cut the file at a random byte."""
    if kind == "truncate":
        return data[:rng.randrange(len(data))]
    b = bytearray(data)
    for _ in range(rng.randint(1, most)):
        b[rng.randrange(len(b))] = rng.randrange(256)
    return bytes(b)


def mutate_log(data: bytes, rng: random.Random) -> bytes:
    if not data:
        return data
    kind = rng.choice(["flip", "truncate", "delete", "repeat", "swap_columns", "cell", "garbage_line", "encoding",
                       "delimiter", "empty", "header_only", "long_line", "shuffle_rows"])
    text = data.decode("utf-8", errors="replace")
    lines = _lines(text)
    body = [i for i, ln in enumerate(lines) if ln.strip() and not ln.startswith("#")]
    if kind in ("flip", "truncate"):
        return _damage(data, kind, rng, 20)
    if kind == "delete" and body:
        for _ in range(rng.randint(1, 50)):
            if len(lines) > 1:
                del lines[rng.randrange(len(lines))]
    elif kind == "repeat" and body:
        i = rng.choice(body)
        lines[i:i] = [lines[i]] * rng.randint(1, 30)
    elif kind == "swap_columns" and body:
        a, b = rng.sample(range(len(lines[body[0]].split(","))), 2) if len(lines[body[0]].split(",")) > 1 else (0, 0)
        out = []
        for ln in lines:
            cells = ln.rstrip("\n").split(",")
            if len(cells) > max(a, b):
                cells[a], cells[b] = cells[b], cells[a]
            out.append(",".join(cells) + "\n")
        lines = out
    elif kind == "cell" and len(body) > 1:
        for _ in range(rng.randint(1, 5)):
            i = rng.choice(body[1:])
            cells = lines[i].rstrip("\n").split(",")
            cells[rng.randrange(len(cells))] = rng.choice(VALUES)
            lines[i] = ",".join(cells) + "\n"
    elif kind == "garbage_line" and body:
        lines.insert(rng.choice(body), "".join(chr(rng.randrange(32, 0x2FF)) for _ in range(rng.randint(1, 80))) + "\n")
    elif kind == "encoding":
        enc = rng.choice(["utf-16", "utf-16-le", "utf-8-sig", "cp1252", "latin-1", "utf-32"])
        return text.encode(enc, errors="replace")
    elif kind == "delimiter":
        d = rng.choice([";", "\t", "|", " ", ":"])
        lines = [ln.replace(",", d) for ln in lines]
    elif kind == "empty":
        return b""
    elif kind == "header_only":
        lines = [ln for ln in lines if ln.startswith("#")] + ([lines[body[0]]] if body else [])
    elif kind == "long_line" and body:
        lines.insert(rng.choice(body), "9" * rng.choice([200_000, 2_000_000]) + "\n")
    elif kind == "shuffle_rows" and len(body) > 2:
        rows = [lines[i] for i in body[1:]]
        k = rng.randrange(len(rows))
        rows[k:k + 20] = reversed(rows[k:k + 20])
        for i, row in zip(body[1:], rows):
            lines[i] = row
    return "".join(lines).encode("utf-8")


def mutate_toml(data: bytes, rng: random.Random) -> bytes:
    if not data:
        return data
    kind = rng.choice(["unit", "value", "delete_line", "duplicate_line", "rename_key", "break", "bom", "utf16", "flip", "truncate"])
    text = data.decode("utf-8", errors="replace")
    lines = _lines(text)
    keyed = [i for i, ln in enumerate(lines) if "=" in ln and not ln.lstrip().startswith("#")]
    if kind == "unit":
        units = [i for i in keyed if lines[i].split("=")[0].strip() == "unit"]
        if units:
            u = rng.choice(UNITS).replace("\\", "\\\\").replace('"', '\\"')
            lines[rng.choice(units)] = f'unit = "{u}"\n'
    elif kind == "value" and keyed:
        i = rng.choice(keyed)
        key = lines[i].split("=")[0]
        lines[i] = f"{key}= {rng.choice(TOML_VALUES)}\n"
    elif kind == "delete_line" and lines:
        del lines[rng.randrange(len(lines))]
    elif kind == "duplicate_line" and keyed:
        i = rng.choice(keyed)
        lines.insert(i, lines[i])
    elif kind == "rename_key" and keyed:
        i = rng.choice(keyed)
        key, _, value = lines[i].partition("=")
        k = key.strip()
        j = rng.randrange(max(1, len(k)))
        lines[i] = f"{k[:j]}{k[j + 1:j + 2]}{k[j:j + 1]}{k[j + 2:]} ={value}"  # two letters swapped
    elif kind == "break":
        lines.insert(rng.randrange(len(lines) + 1), rng.choice(["[columns.time\n", "name = \n", "= 3\n", "[[x]]\n", "a.b.c = {\n"]))
    elif kind == "bom":
        return b"\xef\xbb\xbf" + data
    elif kind == "utf16":
        return text.encode("utf-16")
    elif kind in ("flip", "truncate"):
        return _damage(data, kind, rng, 5)
    return "".join(lines).encode("utf-8")


REAL = Path(__file__).resolve().parents[1] / "tests" / "real"
REAL_LOGS = Path(__file__).resolve().parents[2] / "shared" / "flight_logs"
REAL_ROWS = 3000  # lines of each real log kept as a seed (the header, the pad and the boost)


def _altimeter_seeds(root: Path) -> list:
    """A StratoLogger (DataCap) and an Eggtimer export of one climb, each recognised without a map."""
    t = [i / 20 for i in range(800)]
    h = [0.0 if x < 1 else (min(x - 1, 3) ** 2 * 40 + max(x - 4, 0) * 240 - 16 * max(x - 4, 0) ** 2) / 0.3048 for x in t]
    shapes = {"stratologger": "Time\tAltitude\tTemp.\tVoltage\n" + "".join(f"{a:.2f}\t{b:.0f}\t58.7F\t9.6\n" for a, b in zip(t, h)),
              "eggtimer": "T,Alt,Veloc,FAlt,FVeloc,LDA,N-O,Drogue,Main\n" + "".join(f"{1000 * a:.0f},{b:.0f},0,{b:.1f},0,0,0,0,0\n"
                                                                                 for a, b in zip(t, h))}
    out = []
    for name, text in shapes.items():
        d = root / name
        d.mkdir()
        (d / "flight.csv").write_text(text)
        (d / "vehicle.toml").write_text('name = "altimeter"\nmass = 10.0\nreference_area = 0.008\nreference_length = 1.5\n'
                                        'inertia = 2.0\n')
        out.append(d)
    return out


def _real_seeds(root: Path, logs: Path) -> list:
    """The real logs of ../shared/flight_logs (the first REAL_ROWS lines of each) with the maps and
    vehicles of tests/real, where both folders are here."""
    if not logs.is_dir() or not REAL.is_dir():
        return []
    from testbed.realcases import CASES

    out = []
    for name, (log, cmap, vehicle, _) in CASES.items():
        d = root / f"real-{name}"
        d.mkdir()
        with open(logs / log, "rb") as f:
            (d / "flight.csv").write_bytes(b"".join(line for _, line in zip(range(REAL_ROWS), f)))
        if cmap:
            shutil.copy(REAL / cmap, d / "map.toml")
        shutil.copy(REAL / vehicle, d / "vehicle.toml")
        for table in REAL.glob("*.csv"):
            shutil.copy(table, d / table.name)
        out.append(d)
    return out


def sources(extra, root: Path, real=REAL_LOGS):
    """The seed folders: the bundled samples, altimeter exports, the real logs and ``extra``."""
    folders = sorted(p for p in SAMPLES.iterdir() if (p / "flight.csv").is_file())
    folders += _altimeter_seeds(root) + _real_seeds(root, Path(real))
    for d in extra:
        folders += sorted(p for p in Path(d).iterdir() if (p / "flight.csv").is_file() and (p / "map.toml").is_file())
    return folders


def run_case(folder: Path, rng: random.Random, work: Path):
    """Return (outcome, description, stderr)."""
    case = work / "case"
    if case.exists():
        shutil.rmtree(case)
    case.mkdir()
    files = {name: (folder / name).read_bytes() for name in ("flight.csv", "map.toml", "vehicle.toml", "aero.csv")
             if (folder / name).is_file()}
    for table in folder.glob("*_aero.csv"):  # the real vehicles' tables
        shutil.copy(table, case / table.name)
    what = []
    for _ in range(rng.randint(1, 3)):
        target = rng.choice(["flight.csv", "flight.csv", "map.toml", "vehicle.toml"])
        if target in files:
            files[target] = (mutate_log if target.endswith(".csv") else mutate_toml)(files[target], rng)
            what.append(target)
    for name, data in files.items():
        (case / name).write_bytes(data)
    before = {name: (case / name).read_bytes() for name in files}
    out = case / "telemetry.parquet"
    mapped = ["--map", str(case / "map.toml")] if "map.toml" in files else []  # else recognised by its header
    result = CliRunner().invoke(app, ["ingest", str(case / "flight.csv"), *mapped, "--vehicle",
                                      str(case / "vehicle.toml"), "-o", str(out), "--quiet"])
    err = result.stderr
    changed = [n for n in files if (case / n).read_bytes() != before[n]]
    left = sorted(p.name for p in case.iterdir() if p.name not in files and not p.name.endswith("_aero.csv")
                  and (result.exit_code != 0 or p != out))
    desc = f"{folder.name}: {', '.join(what)}"
    if changed or left:
        return "defect", desc, f"inputs changed {changed}, left behind {left}; " + err
    if result.exit_code == 0 and out.is_file() and err == "":
        return "ok", desc, err
    lines = err.strip().splitlines()
    if result.exit_code == 2 and len(lines) == 1 and lines[0].startswith("rocketid: ") and "Traceback" not in err \
            and not out.exists():
        return "refused", desc, err
    where = ""
    if result.exception is not None and result.exit_code not in (0, 2):
        frame = traceback.extract_tb(result.exception.__traceback__)[-1]
        where = f" [{type(result.exception).__name__}: {result.exception} at {Path(frame.filename).name}:{frame.lineno}]"
    return "defect", desc, f"exit {result.exit_code}: {err.strip().splitlines()[-1] if err.strip() else ''}{where}"


def fuzz(cases: int, seed: int, extra=(), progress=None) -> dict:
    rng = random.Random(seed)
    counts = {"ok": 0, "refused": 0, "defect": 0}
    defects = []
    with tempfile.TemporaryDirectory() as d, tempfile.TemporaryDirectory() as seeds:
        folders = sources(extra, Path(seeds))
        for i in range(cases):
            outcome, desc, err = run_case(rng.choice(folders), random.Random(rng.getrandbits(64)), Path(d))
            counts[outcome] += 1
            if outcome == "defect":
                defects.append((i, desc, err))
            if progress is not None and (i + 1) % 100 == 0:
                progress(i + 1, counts)
    return {"counts": counts, "defects": defects}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", type=int, default=3000)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--logs", nargs="*", default=[], help="more folders of flight.csv + map.toml + vehicle.toml")
    args = ap.parse_args()
    out = fuzz(args.cases, args.seed, args.logs, progress=lambda n, c: print(f"{n} cases: {c}", file=sys.stderr, flush=True))
    c = out["counts"]
    print(f"{args.cases} cases (seed {args.seed}): exit 0 {c['ok']}, exit 2 with a message {c['refused']}, "
          f"anything else {c['defect']}")
    for i, desc, err in out["defects"][:10]:
        print(f"defect at case {i} ({desc}): {err.strip()[:600]}")
    sys.exit(1 if c["defect"] else 0)


if __name__ == "__main__":
    main()
