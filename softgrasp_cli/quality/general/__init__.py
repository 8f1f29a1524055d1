"""The general solver of Q (any number of fingers, every contact): a smoothed dual search
on the sphere, an exact polish of its optimality conditions and a certified lower bound
(docs/quality.md, "The general solver").

Modules, in the order the solver uses them: ``grasp`` (the per-grasp arrays and the exact
dual function), ``dual`` (the smoothed dual and its Newton method), ``kkt`` (the exact
optimality conditions and their polish), ``search`` (the coarse map, the local searches, the
valley of near-symmetric grasps), ``bound`` (the lower bound), ``solver`` (the entry points).
"""

from .solver import radial_value, solve

__all__ = ["solve", "radial_value"]
