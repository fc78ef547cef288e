"""Conversions between the note's units (ft, ft/s, deg) and SI."""

import math

FT = 0.3048               #: metres per foot
FPS = FT                  #: (m/s) per (ft/s)
FPS2 = FT                 #: (m/s2) per (ft/s2)
DEG = math.pi / 180.0     #: radians per degree
NMI = 1852.0              #: metres per nautical mile
