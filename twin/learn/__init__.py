"""Learning: labelled twin datasets and training of the learned ranker."""
