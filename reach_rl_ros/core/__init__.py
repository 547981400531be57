"""The learning core (numpy only): receptive fields, the Q field, action formation, rewards and
the update rules, each equation of the paper in one named function."""
