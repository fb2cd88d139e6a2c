"""Layer 7, studies: a grid of runs (:mod:`.runner`), their reports and figures (:mod:`.reports`,
:mod:`.wave_reports`, :mod:`.plots`) and the netCDF export (:mod:`.export`).

May import: every layer below. Nothing in isph imports it except the command line and the API.
"""
