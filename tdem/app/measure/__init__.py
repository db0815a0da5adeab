"""`tdem compare / diagnose / calibrate` (tdem.app.measure.cli): the application layer of the measurement loop."""
