"""On top of the facade: calibration, validation against the paper, plots, loss map exports and the health residual."""
