"""Gain design: linear plants from Eqs. (10)–(14) and their margins with python-control.

``gain_design.loops`` holds the loop transfer functions — the paper's reduced
models and the exact linearization of :mod:`spacemanip.linearization` with the
sample-and-hold of each rate — and their stability margins.  It reads the
model from :mod:`spacemanip`; gains it designs are data that :mod:`spacemanip`
reads.
"""
