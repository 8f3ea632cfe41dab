"""A training run: the trainer, fit's loop, budget, callbacks, progress, settings, memory estimate and run folder."""
