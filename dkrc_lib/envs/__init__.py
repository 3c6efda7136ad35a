"""What is controlled: Gymnasium's pendulum (``pendulum``), its Lunar Lander (``lander``) and
observation noise (``noise``).

The names of :mod:`.pendulum`, :mod:`.lander` and :mod:`.noise` are re-exported here, so
``from dkrc_lib import envs; envs.make_pendulum()`` and ``envs.make_lander()`` work.
"""

from .lander import *  # noqa: F401,F403
from .lander import __all__ as _lander_all
from .noise import *  # noqa: F401,F403
from .noise import __all__ as _noise_all
from .pendulum import *  # noqa: F401,F403
from .pendulum import __all__ as _pendulum_all

__all__ = [*_pendulum_all, *_lander_all, *_noise_all]
