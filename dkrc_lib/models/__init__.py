"""What is known: the Euler-Lagrange models and their ZOH (``euler_lagrange``), the cost (``costs``).

The names of :mod:`.euler_lagrange` are re-exported here (``models.pendulum_zoh()``).
"""

from . import costs  # noqa: F401
from .euler_lagrange import *  # noqa: F401,F403
from .euler_lagrange import __all__ as _el_all

__all__ = [*_el_all, "costs"]
