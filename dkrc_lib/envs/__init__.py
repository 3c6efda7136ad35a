"""What is controlled: Gymnasium's pendulum (``pendulum``) and observation noise (``noise``).

The names of :mod:`.pendulum` and :mod:`.noise` are re-exported here, so
``from dkrc_lib import envs; envs.make_pendulum()`` works.
"""

from .noise import *  # noqa: F401,F403
from .noise import __all__ as _noise_all
from .pendulum import *  # noqa: F401,F403
from .pendulum import __all__ as _pendulum_all

__all__ = [*_pendulum_all, *_noise_all]
