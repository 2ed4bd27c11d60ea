"""Tools on top of the served lab: the benchmark and the soak test."""
