"""Fuzzing symbio's command line: a seeded mutation corpus and a bounded runner.

``mutants`` makes the cases (mutants of the shipped inputs and hand-made hostile
ones), ``runner`` runs each as a ``symbio`` subprocess under a time limit and an
address-space cap and classifies the outcome; ``test_fuzz`` runs a small sample
and the regression cases of ``tests/data/fuzz/``. See ``README.md``.
"""
