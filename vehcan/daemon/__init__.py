"""The 100 Hz service: rate keeping, the per-tick work, publishing and status."""
