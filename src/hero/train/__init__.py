"""Training of HERO's learned parts: the tracking policy π_t (DAgger from the model-based controller, PPO on mjlab,
ONNX export) with its reference clips, and the recogniser fitted on rendered views.

PyTorch is imported by the modules that need it, never by this package itself, so the run-time tracker works
without it."""
