"""The plant: the simulated robot, its sensors, the obstacles and the referee."""
