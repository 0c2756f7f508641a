"""A campaign's errors by sample rate and excitation, as a Markdown table.

    rocketid campaign benchmarks/campaigns/rate_excitation.toml --out DIR
    python benchmarks/campaign_table.py DIR

Reads the campaign's results dataset and prints, for each rate and excitation, the number of
cases and the medians of the absolute errors of the lift and moment parameters' estimates
against their least-squares references (``err_P_pct``), of the drag coefficient's median and
95th-percentile errors, and of the lift coefficient's RMS error (the paper's section 4.4 as a
table).
"""

from __future__ import annotations

import argparse

import numpy as np
import pandas as pd

from rocketid_cli.stages.campaign.summary import finite_quantile

PARAMETERS = ["cl_alpha", "cl_delta_e", "cm_alpha", "cm_delta_e", "cm_q"]
HEADS = ["cl_α", "cl_δe", "cm_α", "cm_δe", "cm_q"]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", help="the campaign's --out folder")
    args = ap.parse_args()
    rows = pd.read_parquet(f"{args.out}/results")
    ok = rows[rows.status == "ok"]
    print(f"{len(rows)} cases, {len(ok)} ok, {len(rows) - len(ok)} failed")
    print("| rate, excitation | cases | " + " | ".join(HEADS) + " | cd median | cd 95th pct | cl RMS |")
    print("|---|---:|" + "---|" * (len(HEADS) + 3))
    for (rate, excited), g in ok.groupby(["rate", "excitation"]):
        cells = [f"{finite_quantile(np.abs(g[f'err_{p}_pct']), 0.5):.1f} %" for p in PARAMETERS]
        cells += [f"{finite_quantile(g['cd_median_err_pct'], 0.5):.2f} %", f"{finite_quantile(g['cd_p95_err_pct'], 0.5):.2f} %",
                  f"{finite_quantile(g['cl_rms_err_pct'], 0.5):.1f} %"]
        print(f"| {rate:g} Hz, {'doublets' if excited else 'none'} | {len(g)} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
