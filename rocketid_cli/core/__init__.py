"""The numeric core: pure functions of numpy arrays, SI units throughout.

Nothing here knows about files, tables or the command line; only numpy, scipy and
numba (which compiles the filter's and the simulator's inner loops, see ``jit``) are
imported. Units are converted once, at ingest, so these functions
will not protect you from dimensional errors.
"""
