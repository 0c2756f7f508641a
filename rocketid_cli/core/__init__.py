"""The numeric core: pure functions of numpy arrays, SI units throughout.

Nothing here knows about files, tables or the command line; only numpy (and
scipy) are imported. Units are converted once, at ingest, so these functions
will not protect you from dimensional errors.
"""
