"""Ranging models: the paper's, a realistic one and a randomised one, as configs and their numbers.

Every random draw takes explicit uniforms or an explicit key.
"""
