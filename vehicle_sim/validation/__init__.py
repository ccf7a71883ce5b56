"""Validation: paper reproduction (SAE 953763 sections 4-5) and independent references.

* ``absolute``   absolute-coordinate (Cartesian DAE) reference formulation of the vehicle
* ``references`` linear bicycle, quarter car, static loads, understeer gradient
* ``paper``      Tables 1-2 and Figs 5-10 reproduction
* ``report``     report.md / results.json / figures for ``vehicle-sim validate``
"""
