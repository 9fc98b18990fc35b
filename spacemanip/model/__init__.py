"""The model: the generated functions of each compliance variant, their vectors' layout, their build, the contact law.

No setting lives here: :mod:`spacemanip.config` gives the model its numbers.
"""
