"""Modified artificial potential field (Sun, Yin and Li) planning core and the planner node."""
