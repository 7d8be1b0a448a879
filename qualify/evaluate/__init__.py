"""Metrics on a run's signal table: tracking, surplus torque, frequency response."""
