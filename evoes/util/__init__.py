"""Small shared parts: argument checks, errors, signatures, registries, bounded reads, driver threads."""
