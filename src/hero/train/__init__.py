"""Learning the tracking policy π_t: the network, DAgger from the model-based controller, ONNX export.

PyTorch is imported by the modules that need it (policy_network, dagger's training step, export), never by
this package itself, so the run-time tracker works without it."""
