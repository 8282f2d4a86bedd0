"""The IR: the grounded, factored MDP every front end produces and every backend reads.

``values`` (ground values), ``expr`` (expression nodes), ``model`` (variables,
CPDs, actions, rewards, the ``Model``), ``validate`` (the validator every load
runs) and ``json_form`` (the exact JSON form). This package imports nothing
else of symbio but ``symbio.errors``.
"""
