"""What jaxclunk needs from JAX and XLA: the CPU runtime policy, the persistent compilation
cache, exported (serialised) programs, the compile clock, and input validation.
"""
