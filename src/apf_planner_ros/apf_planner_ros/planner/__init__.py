"""Pure cores of the planner node: parameters, world model, command shaping, controller."""
