"""Playing games and measuring them: ``rollouts``, ``metrics``, ``analysis``, ``strategies`` and
``uncertainty`` (the README's module table says what each holds). Import the module you need:
this package imports none of them, so that code which needs one does not depend on the others."""
