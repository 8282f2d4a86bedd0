"""The DDC front end (HYPE's Dynamic Distributional Clauses).

Phases, in order: ``program`` (clauses, includes, classification) and
``observations``; ``rules`` (timed clauses in normal form); ``ground`` and
``asp`` (relaxed-reachability grounding); ``dist``, ``frame`` and ``lower``
(distributions, frame axioms, instances to IR entries). ``frontend`` runs
them; ``prolog`` holds the Prolog reader and engine they share.
"""
