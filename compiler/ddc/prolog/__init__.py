"""Prolog as DDC needs it.

``terms`` (located terms and list helpers), ``lexer`` (tokens), ``operators``
(the operator table and ``op/3``), ``reader`` (ISO terms with DDC's
operators), ``engine`` (the solver for the static knowledge base) with its
``builtins``, and ``bridge`` (terms to IR values and back).
"""
