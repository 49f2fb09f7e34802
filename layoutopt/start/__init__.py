"""The start: a layout for a mesh and a valid initial embedding of it (paper Section 7.1
"Noise", Appendix C), after the overlay stage (which checks validity) and before the energy.

``methods`` makes layouts by name (:func:`~layoutopt.start.methods.make_layout`), ``cage`` is
the :class:`~layoutopt.start.cage.Cage` they return, which carries its frame
(``docs/architecture.md``, "Frames"), ``validate`` names where a cage's embedding fails (the check
automatic layouts are given), ``repair`` routes arcs anew when a projection is invalid,
``initial`` is a run's initial embedding (the projection or its thinned repair), ``transfer``
moves an embedding to another triangulation of its surface, checked.
"""
