"""isph: truly incompressible SPH for violent free-surface water flows.

Implements the C1_KI ISPH method of Zheng, Ma, Shao & Khayyer (2017), Water 9:400.
"""

__version__ = "0.1.0"
