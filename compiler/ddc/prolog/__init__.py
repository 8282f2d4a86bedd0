"""Prolog as DDC needs it: terms, an ISO reader with DDC's operators, an engine."""
