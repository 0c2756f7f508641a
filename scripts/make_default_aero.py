"""Write the bundled default vehicle's predicted coefficient table (rocketid_cli/data/default_aero.csv).

A finned 120 mm rocket with all-moving tail fins, in the style of a Barrowman/DATCOM
estimate: lift and moment slopes scale with the Prandtl-Glauert factor, drag rises in the
transonic range, and the lift carries a small cubic term in alpha so that the paper's
linear model (eq. 4) is an approximation of the table, as it is of a real vehicle.

    python scripts/make_default_aero.py
"""

from pathlib import Path

import numpy as np

MACH = [0.0, 0.2, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0, 1.2]
ALPHA = [-0.3, -0.2, -0.15, -0.1, -0.05, 0.0, 0.05, 0.1, 0.15, 0.2, 0.3]
ELEVATOR = [-0.25, -0.1, 0.0, 0.1, 0.25]
CD0 = [0.42, 0.40, 0.39, 0.39, 0.40, 0.41, 0.44, 0.50, 0.62, 0.60]


def coefficients(mach, alpha, elevator, cd0):
    pg = 1.0 / np.sqrt(max(1.0 - mach**2, 0.19))  # Prandtl-Glauert, capped near Mach 1
    cl = 10.0 * pg * alpha - 12.0 * alpha**3 + 6.0 * pg * elevator
    cd = cd0 + 1.8 * alpha**2
    cm = -1.3 * pg * alpha - 2.6 * pg * elevator + 3.0 * alpha**3
    cm_q = -8.0 * pg
    return cd, cl, cm, cm_q


def main():
    out = Path(__file__).resolve().parent.parent / "rocketid_cli" / "data" / "default_aero.csv"
    lines = ["mach,alpha,elevator,cd,cl,cm,cm_q"]
    for m, cd0 in zip(MACH, CD0):
        for a in ALPHA:
            for e in ELEVATOR:
                cd, cl, cm, cmq = coefficients(m, a, e, cd0)
                lines.append(f"{m:g},{a:g},{e:g},{cd:.6f},{cl:.6f},{cm:.6f},{cmq:.6f}")
    out.write_text("\n".join(lines) + "\n", encoding="utf-8")
    print(f"wrote {out} ({len(lines) - 1} rows)")


if __name__ == "__main__":
    main()
