"""f_semantic: goal segmentation for the phase switch and the exploit module."""
