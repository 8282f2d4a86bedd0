"""Authoring help-type domains: the help library's RDDL generator (``help_rddl``) and ``symbio new`` (``new``)."""
