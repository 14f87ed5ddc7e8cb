"""Exploration networks: the recurrent actor-critic and its task encoders."""
