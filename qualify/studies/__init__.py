"""Studies that turn the seed's qualitative results into numbers."""
