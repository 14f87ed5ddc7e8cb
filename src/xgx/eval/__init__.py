"""Evaluation: metrics (`metrics`), the ObjectNav evaluation loop and reports (`objectnav`)."""
