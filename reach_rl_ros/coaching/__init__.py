"""Coaching (the report): a frozen teacher leads, the learner learns from the difference."""
