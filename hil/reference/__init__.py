"""The float64 references, written from the thesis: what the firmware cores
are checked against (shadow checks, equivalence tests).

* ``coverage``: Algorithm 1 (§5.2) and its learning laws (Ch. 4)
* ``halpha``: Chapter 3's unified cost H_alpha and its gradient, the Voronoi
  limit, the potential field
* ``camera*``: Algorithm 2 (§6.3)
"""
