"""Environments behind one observation contract: MiniGrid adapters and 3D ObjectNav."""
