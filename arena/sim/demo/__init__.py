"""`arena demo`'s simulated side: the arena as data, its cameras in processes, robots and bots."""
