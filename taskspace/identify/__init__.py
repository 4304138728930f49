"""Identification of link parameters from joint angles and end-effector positions (paper, section 3)."""
