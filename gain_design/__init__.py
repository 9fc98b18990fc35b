"""Gain design: linear plants from Eqs. (10)–(14) and PI/PD synthesis with python-control.

Reads the model from :mod:`spacemanip`; writes gains that :mod:`spacemanip` reads.
"""
