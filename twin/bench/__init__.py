"""Benchmark: the Table I protocol in the twin and its report."""
