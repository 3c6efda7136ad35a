"""dkrc_lib: the helper library of the companion to Hao & Han (2020).

The folders show the architecture, from the bottom up (a lower layer never imports
a higher one):

``config``, ``artifacts``
    configuration base, argument checks and ``RunError``; atomic writes and safe loads (JSON,
    safetensors).
``envs``
    what is controlled: ``pendulum`` (Gymnasium's Pendulum-v1, its exact update and cost),
    ``lander`` (LunarLander-v3, continuous: the landed test, exploration data),
    ``noise`` (multiplicative observation noise).
``models``
    what is known: ``euler_lagrange`` (the equation of motion, its linearisations and ZOH),
    ``costs`` (the environment's cost as quadratic weights).
``evaluate``
    playing games and measuring them: ``rollouts``, ``metrics``, ``analysis``, ``strategies``
    (the paper's comparisons of control strategies).
``learn``
    what is learned: ``transitions`` (data), ``dkrc`` (the lift and its training), ``bilinear`` (dkrc-mpc's global bilinear lifted model), ``ddpg``,
    ``sb3`` (stable-baselines3 agents), ``nets`` (the MLP builder).
``control``
    how to act: ``mpc``, ``lqr``, ``local`` (local models), ``optimal`` (dynamic programming),
    ``policies`` (every pendulum controller as a policy), ``lander`` (the lander's controllers).
``book``
    the book's machinery: ``profiles``, ``paths``, ``paper`` (transcribed values and claims),
    ``ledger``, ``parameters``, ``pipeline`` (papermill, then Jupyter Book, and the execution-status
    page), ``plots``, ``animation`` (games played in the page), ``pages`` (what a page shows: the
    parameters it ran with, rounded tables, the report's ledger).
``registry``, ``comparison``, ``sweep``
    controllers by name, trained or loaded; every controller on the same games; sweeps over
    seeds and settings, serially or on Ray.
``cli``
    ``python -m dkrc_lib {chapters,run,evaluate,sweep,build}``.
"""

__version__ = "0.1.0"
