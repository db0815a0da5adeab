"""`tdem compare / diagnose / calibrate` (tdem.measure.cli): the application layer of the measurement loop."""
