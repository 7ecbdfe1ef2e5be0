"""Learning on the co-simulated plant: the closed-loop training of the paper's network and its comparison."""
