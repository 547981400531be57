"""Learners: the one trial loop (a batch of learners), the event-stepped adapter the nodes
drive, the compiled port of the loop, and weight files."""
