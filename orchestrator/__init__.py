"""The orchestrator: the cosim CLI that starts, supervises and logs runs."""
