"""base: what every stage may use -- the version, the atomic file writer, interrupts,
the executors and the native compiler.
"""
