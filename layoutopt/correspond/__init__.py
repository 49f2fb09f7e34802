"""Maps between two surfaces through one layout embedded on both (paper, Section 7.6): the common
layout (:mod:`~layoutopt.correspond.common`, :mod:`~layoutopt.correspond.align`), the per-patch map
(:mod:`~layoutopt.correspond.map`) and data transfer (:mod:`~layoutopt.correspond.transfer`)."""
