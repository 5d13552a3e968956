"""Controllers: the static methods, GEO and trained policies, registered by name.

No brax.
"""
