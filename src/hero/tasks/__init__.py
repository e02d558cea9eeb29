"""Episodes end to end: a reach (plan → track → replan → judge against the simulator's true palm)."""
