"""Shapes of a site behind one protocol (:mod:`ltlplan.geometry.shapes`) and the labels the
stages read from them (:mod:`ltlplan.geometry.labels`).

The public names of both modules (their ``__all__``) are the package's, so a shape added to
``shapes.py`` is ``ltlplan.geometry.<Name>`` without editing this file. The compiled formulas
(:mod:`ltlplan.geometry.compiled`) are imported explicitly, by the loop only, so that planning
never pays for numba.
"""

from ltlplan.geometry.labels import *
from ltlplan.geometry.shapes import *
