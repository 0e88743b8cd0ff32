"""Reusable numerics (numpy only, no I/O): IIR filters and recursive least squares."""
