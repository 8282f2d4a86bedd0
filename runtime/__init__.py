"""The robot's loop: sessions over a hierarchy of domains, a simulated world, a planner service.

``robot`` (the robot file), ``patterns`` (its value patterns), ``session``
(a domain planning root after root; the hierarchy), ``world`` (the
simulated world the loop acts in), ``run`` (``symbio run``: simulated days)
and ``serve`` (``symbio serve``: JSON lines for a robot's executor).
"""
