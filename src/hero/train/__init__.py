"""Training of HERO's learned parts: the tracking policy π_t (PPO on mjlab) with its reference clips, and the recogniser fitted on rendered views."""
