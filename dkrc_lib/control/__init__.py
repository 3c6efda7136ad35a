"""How to act: MPC (``mpc``), LQR (``lqr``), local models (``local``), the DP optimum (``optimal``),
and every controller as a policy (``policies``)."""
