"""Trackers behind one interface (PD baseline, whole-body controller, learned policy) and the HERO loop."""
