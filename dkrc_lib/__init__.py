"""dkrc_lib: the helper library of the companion to Hao & Han (2020).

The module map (each module, from the bottom layer up, and what it holds) is the table "The
library" in the repository's README; ``tests/test_layers.py`` holds the code to it.
"""

__version__ = "0.1.0"
