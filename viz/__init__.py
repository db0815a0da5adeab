"""Visualisation of tdem runs (Rerun recordings). The engine never imports this package."""
