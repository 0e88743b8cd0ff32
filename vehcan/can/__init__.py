"""The only package that imports python-can or cantools: bus, log reading, codec, E2E, message
health."""
