"""`gplc paper`: Section 4 of the paper end to end, from scenario to report.

Runs every case of Section 4 into one HDF5 file each, draws the equivalents of Figures 1-6,
animates the head-on runs, maps the analytic prediction against simulation, and writes
`report.md` and `readme_numbers.md` (the phrases README.md quotes).

Modules, each depending only on those above it:
`layout` the cases and where every file goes; `measures` numbers computed from run files;
`claims` the paper's claims, each decided by a measured number; `report` the report text;
`readme` the README phrases; `pipeline` running it all (`reproduce`).
"""

from .layout import BACKENDS, DEFAULT_BACKEND, SCENARIO, OutputExistsError
from .pipeline import reproduce

__all__ = ["BACKENDS", "DEFAULT_BACKEND", "SCENARIO", "OutputExistsError", "reproduce"]
