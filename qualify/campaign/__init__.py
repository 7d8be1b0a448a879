"""Campaigns: YAML authoring, validation, and expansion into runs."""
