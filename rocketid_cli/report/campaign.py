"""The campaign summary's figures and its HTML (inline SVG) and Markdown (PNG) files."""

from __future__ import annotations

import re
import shutil
import tempfile
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

from .. import __version__
from ..tables import atomic_write
from .figures import STYLE, plt
from ..stages.campaign_summary import finite_quantile
from .render import _env, _svg

DOTS = "#1f77b4"
LINES = ("#1f77b4", "#d62728", "#2ca02c", "#9467bd")


def _against(frame, d, groups, metrics):
    """The four error metrics against one dispersion: every case as a dot, the group medians joined."""
    with plt.rc_context(STYLE):
        fig, axes = plt.subplots(1, len(metrics), figsize=(11.0, 3.0), layout="constrained")
        ok = frame[frame["status"] == "ok"]
        stats = list(groups(ok, d))
        categorical = d.kind == "choice" and not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in d.values)
        for ax, (col, label) in zip(axes, metrics):
            if d.kind == "choice":
                for i, (_, x, rows) in enumerate(stats):
                    ax.plot(np.full(len(rows), float(i) if categorical else float(x)), rows[col].to_numpy(dtype=float), "o",
                            ms=3, alpha=0.35, color=DOTS, label="case" if i == 0 else None)
            if d.kind == "range":
                ax.plot(ok[d.column], ok[col], "o", ms=3, alpha=0.35, color=DOTS, label="case")
            xm = [float(i) if categorical else float(x) for i, (_, x, _) in enumerate(stats)]
            ym = [finite_quantile(rows[col], 0.5) for _, _, rows in stats]
            ax.plot(xm, ym, "-s", color="#d62728", ms=4, label="median")
            if categorical:
                ax.set_xticks(xm, [name for name, _, _ in stats])
            ax.set_xlabel(d.name)
            ax.set_title(label, fontsize=8)
        axes[0].legend(loc="best")
    return fig


def _rate_claim(frame):
    """The paper's §4.4 claim: the lift parameters' error against sample rate, with and without excitation."""
    ok = frame[frame["status"] == "ok"]
    with plt.rc_context(STYLE):
        fig, axes = plt.subplots(1, 2, figsize=(9.0, 3.2), layout="constrained")
        split = [(None, ok)] if "excitation" not in ok else [(v, ok[ok["excitation"] == v]) for v in (False, True)]
        for ax, p in zip(axes, ("cl_alpha", "cl_delta_e")):
            for (exc, rows), color in zip(split, LINES):
                if not len(rows):
                    continue
                med = rows.groupby("rate")[f"err_{p}_pct"].apply(lambda s: finite_quantile(np.abs(s), 0.5))
                q90 = rows.groupby("rate")[f"err_{p}_pct"].apply(lambda s: finite_quantile(np.abs(s), 0.9))
                name = "" if exc is None else ("excited" if exc else "not excited")
                ax.plot(med.index, med.to_numpy(), "-o", color=color, label=f"median {name}".strip())
                ax.plot(q90.index, q90.to_numpy(), ":", color=color, label=f"90th percentile {name}".strip())
            ax.set_xscale("log")
            rates = sorted(ok["rate"].unique())
            ax.set_xticks(rates, [f"{r:g}" for r in rates])
            ax.minorticks_off()
            ax.set_xlabel("sample rate (Hz)")
            ax.set_ylabel(f"{p} error, absolute (%)")
            ax.set_title(f"{p} against the least-squares reference", fontsize=8)
        axes[0].legend(loc="best")
    return fig


def figures(campaign, frame):
    from ..stages.campaign_summary import METRICS, _with_abs, groups

    frame = _with_abs(frame)
    out = []
    names = {d.name for d in campaign.dispersions}
    rate = next((d for d in campaign.dispersions if d.name == "rate"), None)
    if rate is not None and (rate.kind == "range" or len(rate.values) > 1):
        out.append(("rate-claim", "Lift parameters' error against sample rate" + (", with and without excitation"
                                                                             if "excitation" in names else ""),
                    _rate_claim(frame)))
    for d in campaign.dispersions:
        if (d.kind == "choice" and len(d.values) > 1) or d.kind == "range":
            out.append((d.column, f"Errors against {d.name}", _against(frame, d, groups, METRICS)))
    return out


def write_summary(campaign, frame, out_dir, generated_at=None):
    """Write ``summary.html`` (self-contained) and ``summary.md`` (with ``summary_files/``) in ``out_dir``."""
    from markupsafe import Markup

    from ..stages.campaign_summary import summarise

    s = summarise(campaign, frame)
    ctx = {"s": s, "version": __version__,
           "generated_at": generated_at or datetime.now(timezone.utc).strftime("%Y-%m-%d %H:%M:%S UTC")}
    out_dir = Path(out_dir)
    figs = figures(campaign, frame)
    html = _env().get_template("campaign.html.j2").render(
        figures=[{"key": k, "title": t, "svg": Markup(_svg(f))} for k, t, f in figs], **ctx)
    html_path = out_dir / "summary.html"
    atomic_write(html_path, lambda tmp: Path(tmp).write_text(html, encoding="utf-8"))
    folder = out_dir / "summary_files"
    staging = Path(tempfile.mkdtemp(dir=out_dir, prefix=".summary_files."))
    staging.chmod(0o755)
    try:
        items = []
        for i, (key, title, fig) in enumerate(figs, start=1):
            name = f"figure{i:02d}-{key}.png"
            fig.savefig(staging / name, format="png", dpi=110, metadata={"Software": None}, bbox_inches="tight")
            items.append({"key": key, "title": title, "path": f"summary_files/{name}"})
        md = re.sub(r"\n{3,}", "\n\n", _env().get_template("campaign.md.j2").render(figures=items, **ctx))
        if folder.exists():
            shutil.rmtree(folder)
        staging.rename(folder)
        md_path = out_dir / "summary.md"
        atomic_write(md_path, lambda tmp: Path(tmp).write_text(md, encoding="utf-8"))
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    for _, _, fig in figs:
        plt.close(fig)
    return html_path, md_path
