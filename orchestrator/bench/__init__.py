"""``cosim bench``: what one lock-step costs.
"""
