"""Peers: the same closed loop written plainly, as an engineer would, to measure ours against."""
