"""The search: its state with ask and tell (``ask_tell``), its random streams (``seeds``) and one
update from a generation's outcome (``gradient_step``)."""
