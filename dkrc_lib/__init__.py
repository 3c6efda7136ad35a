"""dkrc_lib: the helper library of the companion to Hao & Han (2020).

Modules, by topic: ``envs`` (Gymnasium's pendulum), ``models`` (Euler-Lagrange
models and ZOH), ``metrics``, ``paper`` (transcribed values and claims),
``ledger`` (what each chapter measured), ``artifacts`` (safe I/O),
``profiles`` (run scales), ``pipeline`` (notebooks -> book), ``plots``.
"""

__version__ = "0.1.0"
