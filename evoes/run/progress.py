"""``fit``'s progress bar: a total and an ETA for whichever budget is nearest to running out."""

import numpy as np
from tqdm.auto import tqdm

from evoes.run.budget import Budget

#: How each limit reads on the bar: its description and unit.
LOOKS = {"generations": ("generations", "gen"), "env_steps": ("env steps", "step"), "seconds": ("seconds", "s")}


class Progress:
    """A tqdm bar in the units of the budget nearest to running out (generations, env steps or
    seconds: with several budgets it follows the one with the largest share spent). Its rate, and
    so its ETA, is the average since the ``fit`` call began (``smoothing=0``), in those units."""

    def __init__(self, budget: Budget, enabled: bool):
        self.budget = budget
        self.start = budget.spent()
        position = self._position()
        del position["n"]  # tqdm starts at ``initial``
        self.bar = tqdm(disable=not enabled, smoothing=0, dynamic_ncols=True, **position)

    def _position(self) -> dict:
        """The bar's description, unit, total, count and starting count for the nearest budget."""
        name = self.budget.nearest()
        desc, unit = LOOKS[name]
        value = (lambda v: round(v, 1)) if name == "seconds" else int
        total = getattr(self.budget, name)
        return {
            "desc": desc,
            "unit": unit,
            "total": total,
            "n": value(min(self.budget.spent()[name], total)),
            "initial": value(min(self.start[name], total)),
        }

    def advance(self, record: dict) -> None:
        """After a generation: the budget's new position, the generation's speed, BC spread and best fitness."""
        for key, value in self._position().items():
            setattr(self.bar, key, value)
        self.bar.set_postfix(
            steps_per_s=f"{record['env_steps'] / max(record['seconds'], 1e-9):,.0f}",
            bc_std=f"{np.mean(record['bc_std']):.3g}",
            fitness_max=f"{record['fitness_max']:.3g}",
        )

    def close(self) -> None:
        self.bar.close()
