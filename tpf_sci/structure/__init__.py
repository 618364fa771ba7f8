"""Structure generation: truss, mirrors, the spacecraft FE model and the cache of its solution."""
