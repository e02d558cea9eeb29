"""Training: the learned models HERO ships or loads, fitted on collected or rendered data."""
