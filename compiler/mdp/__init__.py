"""What every backend consumes: the IR turned into something that computes.

``evaluate`` (expressions compiled to numpy closures over batches of states),
``simplify`` (partial evaluation), ``program`` (a model specialised to one
action), ``flatten`` (the flat model: reachable states, CSR transitions),
``sampler`` (sampling and likelihoods on the factored model) and
``simulator`` (vectorised episodes). Imports only the IR.
"""
