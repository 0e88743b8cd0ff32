"""The only package that imports python-can or cantools: bus, codec, E2E, message health."""
