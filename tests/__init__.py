"""cvxtopp test suite."""
