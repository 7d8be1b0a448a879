"""Measured rig logs qualified like simulated runs, and the rig model checked against them."""
