"""A frozen copy of the simulator as it was before the fast paths (main at 8df9df0).

``dynamics``, ``controllers``, ``forces`` and ``signals`` of that commit, unchanged except
that they import one another from this package, so that ``simulate_speed.py`` can time the
old code paths against the new ones in the same run and check that the results agree to
the bit. Not part of the package; do not edit (a baseline that moves measures nothing).
"""
