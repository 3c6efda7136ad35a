"""dkrc_lib: the helper library of the companion to Hao & Han (2020).

The module map (each module, from the bottom layer up, and what it holds) is the table "The
library" in the repository's README; ``tests/test_layers.py`` holds the code to it.

Importing the package pins the numeric libraries' code paths first (:mod:`dkrc_lib.numerics`),
before any of them loads, so that the same seed gives the same numbers on any x86-64 machine.
"""

from . import numerics

numerics.pin()

__version__ = "0.1.0"
