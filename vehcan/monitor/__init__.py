"""``vehcan monitor``: what vehcan publishes, decoded and checked, live or from a log (docs/monitor.md)."""
