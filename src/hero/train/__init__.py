"""Training of the learned parts of HERO: the tracking policy π_t (PPO on mjlab), with its reference-clip library."""
