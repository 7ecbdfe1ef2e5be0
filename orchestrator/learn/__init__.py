"""Learning on the co-simulated plant: the Gymnasium environment (env*.py; registered by importing
``orchestrator.envs``), the closed-loop training of the paper's network and its comparison."""
