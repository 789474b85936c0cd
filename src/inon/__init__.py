"""inon: tell whether a dropped object landed IN or ON another object.

Implements and extends "Improving Robot Success Detection using Static Object Data"
(Scalise, Thomason, Bisk, Srinivasa, IROS 2019).
"""

__version__ = "0.1.0"
