"""How to act: MPC, LQR, local models, the optimum, the policies (see the README's table "The library" for what each module holds)."""
