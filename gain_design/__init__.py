"""Gain design: linear plants from Eqs. (10)–(14) and their margins with python-control.

Installed as ``spacemanip.gain_design`` (the folder stays at the
repository's top).  ``spacemanip.gain_design.loops`` holds the loop transfer
functions — the paper's reduced models and the exact linearization of
:mod:`spacemanip.gain_design.linearization` with the sample-and-hold of each
rate — and their stability margins.  It reads the model from
:mod:`spacemanip`; gains it designs are data that :mod:`spacemanip` reads, and
its ``tune`` joins the command line by an entry point
(:mod:`spacemanip.gain_design.command`), which the command line never imports.

``spacemanip design`` is the same package's: the requirement
(:func:`spacemanip.gain_design.requirement.load_requirement`), the search and
its certificate (:func:`spacemanip.gain_design.search.design_configuration`,
:mod:`spacemanip.gain_design.certificate`), what no gains can change
(:mod:`spacemanip.gain_design.physical_limits`) and the folder it writes
(:func:`spacemanip.gain_design.design_report.write_design`).
"""
