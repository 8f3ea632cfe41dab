"""The version of evoes: a leaf module, so that what records it (exports, checkpoints) need not
import the package's root."""

__version__ = "0.1.0"
