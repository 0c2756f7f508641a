"""Write the report as one self-contained HTML file (inline SVG and CSS) or as Markdown with PNG files."""

from __future__ import annotations

import io
import math
import re
import shutil
import tempfile
from datetime import datetime, timezone
from pathlib import Path

from jinja2 import Environment, PackageLoader, select_autoescape

from .. import __version__
from ..tables import atomic_write
from . import figures


def _fmt(value, unit=""):
    if value is None:
        return "–"
    if isinstance(value, float):
        return f"{value:.4g}{unit}"
    return f"{value}{unit}"


def _diff(value, digits=1):
    """A signed difference in brackets, or nothing where there is none."""
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return ""
    return f" ({value:+.{digits}f})"


def _num(value, digits=2):
    """A number with ``digits`` decimals, or a dash when there is none (NaN, None)."""
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "–"
    return f"{value:.{digits}f}"


_MARKDOWN_SPECIAL = str.maketrans({"\\": "\\\\", "|": "\\|", "*": "\\*", "`": "\\`", "<": "\\<", "\n": " ", "\r": " "})


def markdown_text(value) -> str:
    """Return ``value`` as Markdown text that renders as written, also inside a table cell:
    the characters GitHub-flavoured Markdown reads as syntax are escaped ("|r| <= 0.9" would
    otherwise split a table's row)."""
    return str(value).translate(_MARKDOWN_SPECIAL)


def _env(markdown=False):
    # HTML templates escape what they insert (autoescape); Markdown ones escape Markdown's
    # syntax instead, never HTML's (an apostrophe became &#39;).
    env = Environment(loader=PackageLoader("rocketid_cli.report", "templates"),
                      autoescape=select_autoescape(["html", "html.j2"], default_for_string=False), keep_trailing_newline=True,
                      finalize=(lambda v: markdown_text(v) if isinstance(v, str) else v) if markdown else None)
    env.globals["fmt"] = _fmt
    env.globals["num"] = _num
    env.globals["diff"] = _diff
    return env


def _context(summary, generated_at):
    ref = summary.series.get("param_reference")
    return {
        "m": summary.metrics, "ref": ref, "ref_label": summary.series.get("param_reference_label", ""),
        "generated_at": generated_at or datetime.now(timezone.utc).strftime("%Y-%m-%d %H:%M:%S UTC"), "version": __version__,
    }


def _svg(fig) -> str:
    buf = io.StringIO()
    fig.savefig(buf, format="svg", metadata={"Date": None})
    text = buf.getvalue()
    text = text[text.index("<svg"):]  # drop the XML prolog and DOCTYPE: inline in HTML
    return re.sub(r"<metadata>.*?</metadata>\s*", "", text, flags=re.S)  # and the RDF block, with its namespace URIs


def write_all(summary, outputs, generated_at=None):
    """Write each of ``outputs``: a .md as Markdown (:func:`write_markdown`), else HTML
    (:func:`write_html`); the figures are drawn once for all of them."""
    figs = figures.make_all(summary.series)
    try:
        with figures.style():  # saving reads the style too (its SVG ids are salted by it, so the output is repeatable)
            for output in outputs:
                (write_markdown if Path(output).suffix.lower() == ".md" else write_html)(summary, output, generated_at, figs)
    finally:
        figures.close_all(figs)


def write_html(summary, output, generated_at, figs):
    """Write one self-contained HTML file: figures as inline SVG, CSS inline, nothing external.
    ``figs``: the figures, drawn (figures.make_all)."""
    from markupsafe import Markup

    items = [{"key": k, "title": t, "svg": Markup(_svg(f))} for k, t, f in figs]
    html = _env().get_template("report.html.j2").render(figures=items, **_context(summary, generated_at))
    atomic_write(output, lambda tmp: Path(tmp).write_text(html, encoding="utf-8"))


def write_markdown(summary, output, generated_at, figs):
    """Write Markdown with its figures (drawn, figures.make_all) as PNG files in ``<name>_files/`` beside it."""
    ctx = _context(summary, generated_at)
    write_markdown_files(output, figs,
                         lambda items: _env(markdown=True).get_template("report.md.j2").render(figures=items, **ctx))


def write_markdown_files(output, figs, render):
    """Write the Markdown ``render(items)`` returns to ``output``, with the figures ``figs``
    ([(key, title, figure)]) as PNG files in ``<name>_files/`` beside it; ``items`` gives each
    figure's key, title and path relative to ``output``. The folder is staged and renamed into
    place, and the Markdown written atomically after it: a failure leaves neither half-written."""
    output = Path(output)
    folder_name = f"{output.stem}_files"
    final = output.parent / folder_name
    output.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(dir=output.parent, prefix=f".{folder_name}."))
    staging.chmod(0o755)
    try:
        items = []
        for i, (key, title, fig) in enumerate(figs, start=1):
            name = f"figure{i:02d}-{key}.png"
            fig.savefig(staging / name, format="png", dpi=110, metadata={"Software": None})
            items.append({"key": key, "title": title, "path": f"{folder_name}/{name}"})
        md = re.sub(r"\n{3,}", "\n\n", render(items))
        if final.exists():
            shutil.rmtree(final)
        staging.rename(final)
        atomic_write(output, lambda tmp: Path(tmp).write_text(md, encoding="utf-8"))
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
