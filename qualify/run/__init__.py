"""Executing runs: one run in a worker, a campaign on a pool of local processes."""
