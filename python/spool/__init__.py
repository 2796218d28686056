"""Spool's Python side: drive the packaged engine FMUs (FMI 2.0 co-simulation) through fmpy.

Modules, each named after what it holds:

* `spool.cosim` -- the co-simulation master: find, open, instantiate and step an
  FMU, recording every output (the base the multi-FMU masters build on);
* `spool.scenarios` -- the scenarios of `spool run` and their input functions;
* `spool.metrics` -- speed deviation, recovery time, frequency dip, ISO 8528-5;
* `spool.plots` -- the PNGs, in the units engineers read;
* `spool.sweep` -- `spool sweep` on Dask distributed;
* `spool.units` -- conversions between SI and rpm, lb-ft, bar, psi, kW;
* `spool.cli` -- the `spool` command.
"""

__version__ = "0.1.0"
