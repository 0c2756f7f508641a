"""Rendering of the report: figures (matplotlib, Agg) and templates (jinja2). Computes nothing new."""
