"""The pick cycle and the run around it, shared by sim and real runs (no argparse here)."""
